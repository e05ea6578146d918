#include <voxlens/render/Editing.h>

#include <nlohmann/json.hpp>

#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>

namespace voxlens {

using openvdb::Coord;
using openvdb::Vec2d;
using openvdb::Vec3d;

namespace {

/// Settings for a query's rays: plain rays (no lens, no layer behind) of the full-size image.
RenderSettings queryRays(const RenderSettings& settings) {
  RenderSettings s = settings;
  s.lens.reset();
  s.behind = nullptr;
  s.resolutionScale = 1.0;
  return s;
}

/// Full-size pixel centres within a circle, clipped to the image.
std::vector<Vec2d> pixelsInCircle(const Vec2d& centre, double radius, int width, int height) {
  std::vector<Vec2d> pixels;
  const int x0 = std::max(0, int(std::floor(centre.x() - radius))), x1 = std::min(width - 1, int(std::ceil(centre.x() + radius)));
  const int y0 = std::max(0, int(std::floor(centre.y() - radius))), y1 = std::min(height - 1, int(std::ceil(centre.y() + radius)));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const Vec2d p(x + 0.5, y + 0.5);
      if ((p - centre).lengthSqr() <= radius * radius) pixels.push_back(p);
    }
  return pixels;
}

double millisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

std::optional<PickHit> pick(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings, double x,
                            double y) {
  struct Sample {
    Coord voxel;
    RaySample sample;
  };
  std::vector<Sample> samples;
  raycaster.traceRays(camera, queryRays(settings), {Vec2d(x, y)}, [&](std::size_t, const RaySample& s, const Coord& voxel) {
    samples.push_back({voxel, s});
    return SampleUse::Composite;
  });
  if (samples.empty()) return std::nullopt;
  const Sample& first = samples.front();
  PickHit hit{first.voxel, first.sample.value, first.sample.world, first.sample.depth, {}};
  const auto strongest = std::max_element(samples.begin(), samples.end(),
                                          [](const Sample& a, const Sample& b) { return a.sample.weight < b.sample.weight; });
  const Vec3d voxel = raycaster.grid().voxelSize();
  const double reach = strongest->sample.depth + 4.0 * std::max({voxel.x(), voxel.y(), voxel.z()});
  for (auto s = strongest; s != samples.end() && s->sample.depth <= reach; ++s)
    if (hit.shown.empty() || hit.shown.back() != s->voxel) hit.shown.push_back(s->voxel);
  return hit;
}

openvdb::MaskGrid::Ptr selectAt(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                                double x, double y, GrowOptions options, std::optional<PickHit>* hitOut) {
  const std::optional<PickHit> hit = pick(raycaster, camera, settings, x, y);
  if (hitOut) *hitOut = hit;
  if (!hit) {
    auto none = openvdb::MaskGrid::create();
    none->setTransform(raycaster.grid().transform().copy());
    return none;
  }
  options.visible = raycaster.transferFunction().visibleValues();
  options.view = settings.view;
  return growSelection(raycaster.grid(), hit->shown, options);
}

PickedObject selectObject(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings, double x,
                          double y, const GrowOptions& options) {
  const std::string pixel = "pixel " + std::to_string(x) + " " + std::to_string(y);
  if (!(x >= 0.0 && x < settings.width && y >= 0.0 && y < settings.height))
    throw Error(pixel + ": outside the " + std::to_string(settings.width) + "x" + std::to_string(settings.height) + " view");
  std::optional<PickHit> hit;
  PickedObject picked;
  picked.mask = selectAt(raycaster, camera, settings, x, y, options, &hit);
  if (!hit) throw Error(pixel + ": the ray meets nothing visible");
  if (picked.mask->activeVoxelCount() == 0)
    throw Error(pixel + ": the ray meets value " + std::to_string(hit->value) + " but no object grows there");
  picked.hit = *hit;
  picked.facts = selectionFacts(raycaster.grid(), *picked.mask);
  return picked;
}

BrushStroke BrushStroke::fromJson(const std::string& text, const std::string& what) {
  try {
    const auto j = nlohmann::json::parse(text);
    BrushStroke stroke;
    const std::string mode = j.value("mode", std::string("range"));
    if (mode == "range") stroke.mode = BrushMode::Range;
    else if (mode == "magic") stroke.mode = BrushMode::Magic;
    else if (mode == "restore") stroke.mode = BrushMode::Restore;
    else throw errorAbout(what, "brush mode '" + mode + "' is not range, magic or restore");
    if (j.contains("range")) {
      stroke.lo = j["range"].at(0).get<float>();
      stroke.hi = j["range"].at(1).get<float>();
    } else if (stroke.mode != BrushMode::Magic) {
      throw errorAbout(what, "a " + mode + " brush needs \"range\": [lo, hi]");
    }
    stroke.radius = j.value("radius", stroke.radius);
    for (const auto& dab : j.at("dabs")) stroke.dabs.emplace_back(dab.at(0).get<double>(), dab.at(1).get<double>());
    if (stroke.dabs.empty()) throw errorAbout(what, "the stroke has no dabs");
    if (!(stroke.radius > 0.0) || !(stroke.lo <= stroke.hi))
      throw errorAbout(what, "a stroke needs radius > 0 and range lo <= hi");
    return stroke;
  } catch (const nlohmann::json::exception& e) {
    throw errorAbout(what, std::string("malformed brush stroke JSON (") + e.what() + ")");
  }
}

BrushStroke BrushStroke::coalesced() const {
  BrushStroke merged = *this;
  merged.dabs.clear();
  for (const Vec2d& dab : dabs)
    if (merged.dabs.empty() || (dab - merged.dabs.back()).length() >= 0.25 * radius) merged.dabs.push_back(dab);
  return merged;
}

BrushStroke BrushStroke::load(const std::filesystem::path& path) {
  return fromJson(readTextFile(path, "brush stroke"), path.string());
}

openvdb::MaskGrid::Ptr brushStroke(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                                   const openvdb::MaskGrid& removed, const BrushStroke& given,
                                   std::vector<double>* dabMilliseconds) {
  if (!(given.radius > 0.0) || !std::isfinite(given.radius)) throw Error("brush radius must be positive");
  if (!(given.lo <= given.hi)) throw Error("brush range must have lo <= hi");
  const BrushStroke stroke = given.coalesced();
  if (stroke.dabs.size() > BrushStroke::kMaxDabs)
    throw Error("a brush stroke of " + std::to_string(stroke.dabs.size()) + " dabs (" + std::to_string(given.dabs.size()) +
                " given, merged where closer than a quarter of the radius) is over the limit of " +
                std::to_string(BrushStroke::kMaxDabs) + "; split it into shorter strokes");
  const openvdb::FloatGrid& grid = raycaster.grid();
  const ValueIntervals visible = raycaster.transferFunction().visibleValues();
  const bool restore = stroke.mode == BrushMode::Restore;
  auto working = removed.deepCopy();  // what the rays see as removed, updated after each dab
  auto changed = openvdb::MaskGrid::create();
  changed->setTransform(grid.transform().copy());
  RenderSettings s = queryRays(settings);
  // Restore looks for the removed voxels themselves: their cells keep the values around them.
  s.view = VoxelView{working.get(), restore, !restore};

  float lo = stroke.lo, hi = stroke.hi;
  if (stroke.mode == BrushMode::Magic) {
    // Up to the density of what the stroke first meets: the largest value around that voxel.
    if (stroke.dabs.empty()) return changed;
    const std::optional<PickHit> first = pick(raycaster, camera, s, stroke.dabs.front().x(), stroke.dabs.front().y());
    if (!first) return changed;
    auto acc = grid.getConstAccessor();
    lo = -std::numeric_limits<float>::infinity();
    hi = first->value;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) hi = std::max(hi, acc.getValue(first->voxel.offsetBy(dx, dy, dz)));
  }

  tbb::enumerable_thread_specific<std::vector<Coord>> found;
  tbb::enumerable_thread_specific<openvdb::FloatGrid::ConstAccessor> values(grid.getConstAccessor());
  for (const Vec2d& dab : stroke.dabs) {
    const auto start = std::chrono::steady_clock::now();
    for (auto& list : found) list.clear();
    const std::vector<Vec2d> pixels = pixelsInCircle(dab, stroke.radius, settings.width, settings.height);
    raycaster.traceRays(camera, s, pixels, [&](std::size_t, const RaySample&, const Coord& voxel) {
      const float value = values.local().getValue(voxel);
      // Voxels the transfer function hides (air beside an edge) neither change nor shield.
      if (!visible.contains(value)) return SampleUse::Pass;
      const bool inRange = value >= lo && value <= hi;
      if (inRange) found.local().push_back(voxel);
      return inRange || restore ? SampleUse::Pass : SampleUse::Stop;
    });
    auto view = working->getAccessor();
    auto out = changed->getAccessor();
    for (const auto& list : found)
      for (const Coord& c : list) {
        if (restore) view.setValueOff(c);
        else view.setValueOn(c);
        out.setValueOn(c);
      }
    if (dabMilliseconds) dabMilliseconds->push_back(millisecondsSince(start));
  }
  return changed;
}

std::vector<Vec3d> viewDirections(int count) {
  std::vector<Vec3d> directions;
  if (count == 6 || count == 26) {
    for (int x = -1; x <= 1; ++x)
      for (int y = -1; y <= 1; ++y)
        for (int z = -1; z <= 1; ++z) {
          const int axes = std::abs(x) + std::abs(y) + std::abs(z);
          if (axes == 0 || (count == 6 && axes != 1)) continue;
          directions.push_back(Vec3d(x, y, z).unit());
        }
    return directions;
  }
  if (count < 6) throw Error("view directions: need 6 or more, got " + std::to_string(count));
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < count; ++i) {
    const double y = 1.0 - 2.0 * (i + 0.5) / count, r = std::sqrt(1.0 - y * y);
    directions.emplace_back(r * std::cos(golden * i), y, r * std::sin(golden * i));
  }
  return directions;
}

std::vector<Viewpoint> rankViewpoints(const Raycaster& raycaster, const openvdb::MaskGrid& selection,
                                      const Camera& current, const RenderSettings& settings, int directions,
                                      int resolution, const Progress& progress) {
  if (resolution < 8 || resolution > 1024) throw Error("view resolution must be 8..1024 pixels");
  if (directions > 4096) throw Error("view directions: at most 4096, got " + std::to_string(directions));
  const openvdb::CoordBBox box = selection.evalActiveVoxelBoundingBox();
  if (box.empty()) throw Error("best viewpoint: the selection is empty");
  const openvdb::math::Transform& xform = raycaster.grid().transform();
  openvdb::BBoxd bounds;
  for (int corner = 0; corner < 8; ++corner)
    bounds.expand(xform.indexToWorld(Vec3d(corner & 1 ? box.max().x() : box.min().x(),
                                           corner & 2 ? box.max().y() : box.min().y(),
                                           corner & 4 ? box.max().z() : box.min().z())));
  std::vector<Vec3d> candidates = viewDirections(directions);
  candidates.push_back(-current.forward());  // the current direction, framed alike, to compare with

  RenderSettings s = queryRays(settings);
  s.width = s.height = resolution;
  std::vector<Vec2d> pixels;
  for (int y = 0; y < resolution; ++y)
    for (int x = 0; x < resolution; ++x) pixels.emplace_back(x + 0.5, y + 0.5);
  tbb::enumerable_thread_specific<openvdb::MaskGrid::ConstAccessor> inSelection(selection.getConstAccessor());

  std::vector<Viewpoint> ranked;
  for (const Vec3d& d : candidates) {
    const double azimuth = std::atan2(d.x(), d.z()) * 180.0 / M_PI;
    const double elevation = std::asin(std::clamp(d.y(), -1.0, 1.0)) * 180.0 / M_PI;
    Viewpoint view{d, Camera::fitted(bounds, azimuth, elevation), 0};
    std::atomic<std::uint64_t> shown{0};
    raycaster.traceRays(view.camera, s, pixels, [&](std::size_t, const RaySample&, const Coord& voxel) {
      if (inSelection.local().isValueOn(voxel)) shown.fetch_add(1, std::memory_order_relaxed);
      return SampleUse::Stop;
    });
    view.visiblePixels = shown.load();
    ranked.push_back(view);
    if (progress) progress(double(ranked.size()) / double(candidates.size()));
  }
  std::stable_sort(ranked.begin(), ranked.end(),
                   [](const Viewpoint& a, const Viewpoint& b) { return a.visiblePixels > b.visiblePixels; });
  return ranked;
}

}  // namespace voxlens
