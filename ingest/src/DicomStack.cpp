#include "DicomStack.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace voxlens::ingest_internal {

namespace {

// More slices, or pixels a side, than any scanner makes: a resampled grid past this comes from
// damaged positions (one slice kilometres away), not from anatomy.
constexpr int kMaxResampledSide = 65536;

// Slices whose origins drift sideways by more than this many pixels are sheared back; less is
// rounding in the stated positions.
constexpr double kShearPixels = 0.25;

std::string mm(double value) {
  std::ostringstream s;
  s.precision(6);
  s << value << " mm";
  return s.str();
}

/// A slice placed in the stack's frame: its origin along the row, column and normal directions.
struct Placed {
  const DicomSlice* slice;
  double u, v, along;
};

/// The slice's value at fractional pixel (x, y), bilinear; outside its pixel centres, outside.
float bilinear(const DicomSlice& s, double x, double y, float outside) {
  constexpr double kEdge = 1e-6;  // grid points a rounding error past the last pixel centre
  const double maxX = double(s.columns - 1), maxY = double(s.rows - 1);
  if (x < -kEdge || y < -kEdge || x > maxX + kEdge || y > maxY + kEdge) return outside;
  x = std::clamp(x, 0.0, maxX);
  y = std::clamp(y, 0.0, maxY);
  const unsigned x0 = std::min(unsigned(x), s.columns > 1 ? s.columns - 2 : 0u);
  const unsigned y0 = std::min(unsigned(y), s.rows > 1 ? s.rows - 2 : 0u);
  const unsigned x1 = std::min(x0 + 1, s.columns - 1), y1 = std::min(y0 + 1, s.rows - 1);
  const double fx = x - x0, fy = y - y0;
  const float* p = s.values.data();
  const auto at = [&](unsigned i, unsigned j) { return double(p[size_t(j) * s.columns + i]); };
  const double top = (1 - fx) * at(x0, y0) + fx * at(x1, y0);
  const double bottom = (1 - fx) * at(x0, y1) + fx * at(x1, y1);
  return float((1 - fy) * top + fy * bottom);
}

}  // namespace

void stackSlices(std::vector<DicomSlice>& slices, const std::string& where, bool resample, const Warnings& warn,
                 const Progress& progress, Scan& scan) {
  const DicomSlice& reference = slices.front();
  const openvdb::Vec3d row = reference.rowDir, col = reference.colDir, normal = row.cross(col).unitSafe();
  const double sx = reference.spacing[0], sy = reference.spacing[1];
  std::vector<Placed> placed;
  for (const auto& s : slices) {
    if (s.frames != 1) throw errorAbout(s.file, "multi-frame file inside a series of single slices");
    placed.push_back({&s, s.position.dot(row), s.position.dot(col), s.position.dot(normal)});
  }
  std::sort(placed.begin(), placed.end(), [](const Placed& a, const Placed& b) { return a.along < b.along; });

  std::vector<double> gaps;
  for (size_t i = 1; i < placed.size(); ++i) {
    const double gap = placed[i].along - placed[i - 1].along;
    if (gap < 1e-3)
      throw errorAbout(placed[i].slice->file, "duplicate slice position " + mm(placed[i].along) + " (also in " +
                                                  placed[i - 1].slice->file + ")");
    gaps.push_back(gap);
  }
  std::vector<double> sorted = gaps;
  std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2), sorted.end());
  const double median = sorted[sorted.size() / 2];
  const auto [minGap, maxGap] = std::minmax_element(gaps.begin(), gaps.end());
  const bool uniform = (*maxGap - *minGap) <= 0.01 * median;
  if (!resample) {
    for (size_t i = 0; i < gaps.size(); ++i)
      if (gaps[i] > 1.5 * median)
        throw errorAbout(where, "missing slices: a gap of " + mm(gaps[i]) + " between positions " + mm(placed[i].along) +
                                    " and " + mm(placed[i + 1].along) + " (median spacing " + mm(median) +
                                    "); use --resample to interpolate");
    if (!uniform)
      throw errorAbout(where, "non-uniform slice spacing (" + mm(*minGap) + " to " + mm(*maxGap) +
                                  "); use --resample to resample to uniform spacing");
  }

  // Gantry tilt: slice origins that drift sideways instead of stacking along the normal.
  const Placed& front = placed.front();
  double driftPixels = 0.0, driftMm = 0.0;
  double uMin = front.u, uMax = front.u, vMin = front.v, vMax = front.v;
  for (const Placed& p : placed) {
    const double du = p.u - front.u, dv = p.v - front.v;
    if (std::hypot(du / sx, dv / sy) > driftPixels) {
      driftPixels = std::hypot(du / sx, dv / sy);
      driftMm = std::hypot(du, dv);
    }
    uMin = std::min(uMin, p.u), uMax = std::max(uMax, p.u);
    vMin = std::min(vMin, p.v), vMax = std::max(vMax, p.v);
  }
  const bool sheared = driftPixels > kShearPixels;
  const double span = placed.back().along - front.along;
  std::string resampled;
  const auto refuseDamaged = [&](double count, const std::string& what, const std::string& unit) {
    if (count > kMaxResampledSide)
      throw errorAbout(where, what + " would make " + std::to_string(std::llround(count)) + " " + unit + ", more than " +
                                  std::to_string(kMaxResampledSide) + "; the slice positions look damaged");
  };

  // The grid: the slices' own pixels where they stack straight, else a grid that holds them all.
  double u0 = front.u, v0 = front.v;
  int width = int(reference.columns), height = int(reference.rows);
  if (sheared) {
    const double wide = double(reference.columns) + std::ceil((uMax - uMin) / sx - 1e-6);
    const double high = double(reference.rows) + std::ceil((vMax - vMin) / sy - 1e-6);
    refuseDamaged(std::max(wide, high), "shearing the stack back onto an orthogonal grid", "pixels a side");
    u0 = uMin, v0 = vMin, width = int(wide), height = int(high);
    std::ostringstream m;
    m.precision(3);
    m << "gantry tilt of " << std::atan2(driftMm, span) * 180.0 / M_PI << " degrees (slices drift " << driftMm
      << " mm sideways): resampled onto an orthogonal " << width << "x" << height << " grid";
    resampled = m.str();
  }
  const double depthCount = uniform ? double(placed.size()) : std::round(span / median) + 1.0;
  if (!uniform) refuseDamaged(depthCount, "resampling " + mm(span) + " at the median spacing " + mm(median), "slices");
  const int depth = int(depthCount);
  const double step = span / double(depth - 1);
  if (!uniform) {
    std::ostringstream m;
    m.precision(4);
    m << "slice spacing " << *minGap << " to " << *maxGap << " mm: resampled to " << depth << " slices " << step << " mm apart";
    resampled += (resampled.empty() ? "" : "; ") + m.str();
  }

  scan.dims = openvdb::Coord(width, height, depth);
  checkedArrayBytes(where, scan.dims, ScalarType::F32);
  scan.type = ScalarType::F32;
  const size_t gridSlice = size_t(width) * size_t(height);
  scan.bytes.resize(gridSlice * size_t(depth) * sizeof(float));
  float* out = reinterpret_cast<float*>(scan.bytes.data());
  VolumeInfo& info = scan.info;
  info.spacing[2] = step;
  info.origin = u0 * row + v0 * col + front.along * normal;

  if (resampled.empty()) {
    for (int k = 0; k < depth; ++k)
      std::copy(placed[size_t(k)].slice->values.begin(), placed[size_t(k)].slice->values.end(), out + size_t(k) * gridSlice);
    if (progress) progress(1.0);
    return;
  }
  info.attributes["resampled"] = resampled;
  if (warn) warn(where + ": " + resampled);
  float outside = std::numeric_limits<float>::max();
  for (const Placed& p : placed) outside = std::min(outside, *std::min_element(p.slice->values.begin(), p.slice->values.end()));
  size_t below = 0;
  for (int k = 0; k < depth; ++k) {
    // The two acquired slices around this step along the normal, and the weight between them;
    // evenly spaced slices are each one step.
    const double at = front.along + step * k;
    while (!uniform && below + 2 < placed.size() && placed[below + 1].along <= at) ++below;
    const Placed& a = placed[uniform ? size_t(k) : below];
    const Placed& b = uniform ? a : placed[below + 1];
    double t = uniform ? 0.0 : std::clamp((at - a.along) / (b.along - a.along), 0.0, 1.0);
    if (t < 1e-9) t = 0.0;  // a step on an acquired slice keeps its values exactly
    float* slab = out + size_t(k) * gridSlice;
    tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& range) {
      for (int j = range.begin(); j < range.end(); ++j)
        for (int i = 0; i < width; ++i) {
          // Grid point (i, j) in a slice's pixels: whole steps plus the slice's offset, so that a
          // slice without one is sampled at its own pixel centres exactly.
          const auto sample = [&](const Placed& p) {
            return double(bilinear(*p.slice, i + (u0 - p.u) / sx, j + (v0 - p.v) / sy, outside));
          };
          const double lower = t < 1.0 ? sample(a) : 0.0, upper = t > 0.0 ? sample(b) : 0.0;
          slab[size_t(j) * size_t(width) + size_t(i)] = float((1.0 - t) * lower + t * upper);
        }
    });
    if (progress) progress(double(k + 1) / double(depth));
  }
}

}  // namespace voxlens::ingest_internal
