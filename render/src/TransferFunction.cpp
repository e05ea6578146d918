#include <voxlens/render/TransferFunction.h>
#include <voxlens/sparse/Volume.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <limits>
#include <cmath>
#include <sstream>

namespace voxlens {

namespace {

template <typename Point, typename Get>
float interpolate(const std::vector<Point>& points, float value, Get get) {
  if (points.empty()) return 0.0f;
  if (value <= points.front().value) return get(points.front());
  if (value >= points.back().value) return get(points.back());
  const auto hi = std::upper_bound(points.begin(), points.end(), value,
                                   [](float v, const Point& p) { return v < p.value; });
  const auto lo = hi - 1;
  const float t = (value - lo->value) / (hi->value - lo->value);
  return get(*lo) + t * (get(*hi) - get(*lo));
}

template <typename Point>
void requireSorted(const std::vector<Point>& points, const std::string& what) {
  for (size_t i = 1; i < points.size(); ++i)
    if (!(points[i].value > points[i - 1].value))
      throw Error(what + " points must have increasing values");
}

}  // namespace

TransferFunction::TransferFunction(std::vector<ColorPoint> colors, std::vector<OpacityPoint> opacities)
    : colors_(std::move(colors)), opacities_(std::move(opacities)) {
  requireSorted(colors_, "transfer function");
  requireSorted(opacities_, "transfer function");
}

bool TransferFunction::operator==(const TransferFunction& other) const {
  const auto sameColor = [](const ColorPoint& a, const ColorPoint& b) {
    return a.value == b.value && a.r == b.r && a.g == b.g && a.b == b.b;
  };
  const auto sameOpacity = [](const OpacityPoint& a, const OpacityPoint& b) { return a.value == b.value && a.alpha == b.alpha; };
  return std::equal(colors_.begin(), colors_.end(), other.colors_.begin(), other.colors_.end(), sameColor) &&
         std::equal(opacities_.begin(), opacities_.end(), other.opacities_.begin(), other.opacities_.end(), sameOpacity);
}

float TransferFunction::opacity(float value) const {
  return interpolate(opacities_, value, [](const OpacityPoint& p) { return p.alpha; });
}

Rgba TransferFunction::evaluate(float value) const {
  Rgba c;
  c.a = opacity(value);
  if (c.a <= 0.0f) return c;
  c.r = interpolate(colors_, value, [](const ColorPoint& p) { return p.r; });
  c.g = interpolate(colors_, value, [](const ColorPoint& p) { return p.g; });
  c.b = interpolate(colors_, value, [](const ColorPoint& p) { return p.b; });
  return c;
}

float TransferFunction::maxOpacity(float lo, float hi) const {
  float best = std::max(opacity(lo), opacity(hi));
  for (const auto& p : opacities_)
    if (p.value > lo && p.value < hi) best = std::max(best, p.alpha);
  return best;
}

ValueIntervals TransferFunction::visibleValues() const {
  ValueIntervals visible;
  if (opacities_.empty()) return visible;
  constexpr float kInfinity = std::numeric_limits<float>::infinity();
  auto add = [&](float lo, float hi) {
    if (lo > hi) return;
    if (!visible.intervals.empty() && visible.intervals.back().second >= lo)
      visible.intervals.back().second = std::max(visible.intervals.back().second, hi);
    else
      visible.intervals.emplace_back(lo, hi);
  };
  if (opacities_.front().alpha > 0.0f) add(-kInfinity, opacities_.front().value);
  for (size_t i = 0; i + 1 < opacities_.size(); ++i) {
    const OpacityPoint &a = opacities_[i], &b = opacities_[i + 1];
    if (a.alpha <= 0.0f && b.alpha <= 0.0f) continue;
    // A segment from or to zero opacity is visible strictly inside, up to its non-zero end.
    add(a.alpha > 0.0f ? a.value : std::nextafter(a.value, kInfinity),
        b.alpha > 0.0f ? b.value : std::nextafter(b.value, -kInfinity));
  }
  if (opacities_.back().alpha > 0.0f) add(opacities_.back().value, kInfinity);
  return visible;
}

TransferFunction TransferFunction::blend(const TransferFunction& a, const TransferFunction& b, float t) {
  // Opacity on the union of both curves' points, where each curve is exact.
  std::vector<float> values;
  for (const auto& p : a.opacities_) values.push_back(p.value);
  for (const auto& p : b.opacities_) values.push_back(p.value);
  std::sort(values.begin(), values.end());
  values.erase(std::unique(values.begin(), values.end()), values.end());
  std::vector<OpacityPoint> opacities;
  for (float v : values) opacities.push_back({v, (1.0f - t) * a.opacity(v) + t * b.opacity(v)});
  return TransferFunction(a.colors_, opacities);
}

TransferFunction TransferFunction::fromJson(const std::string& text, const std::string& what) {
  try {
    const auto json = nlohmann::json::parse(text);
    std::vector<ColorPoint> colors;
    std::vector<OpacityPoint> opacities;
    for (const auto& c : json.at("colors")) colors.push_back({c.at(0), c.at(1), c.at(2), c.at(3)});
    for (const auto& o : json.at("opacities")) opacities.push_back({o.at(0), o.at(1)});
    if (colors.empty() || opacities.empty()) throw errorAbout(what, "transfer function needs colors and opacities");
    for (const auto& o : opacities)
      if (!(o.alpha >= 0.0f && o.alpha <= 1.0f)) throw errorAbout(what, "opacities must lie in [0, 1]");
    try {
      return TransferFunction(colors, opacities);
    } catch (const Error& e) {
      throw errorAbout(what, e.what());
    }
  } catch (const nlohmann::json::exception& e) {
    throw errorAbout(what, std::string("malformed transfer function JSON (") + e.what() + ")");
  }
}

TransferFunction TransferFunction::load(const std::filesystem::path& path) {
  return fromJson(readTextFile(path, "transfer function"), path.string());
}

std::string TransferFunction::toJson() const {
  nlohmann::json json;
  for (const auto& c : colors_) json["colors"].push_back({c.value, c.r, c.g, c.b});
  for (const auto& o : opacities_) json["opacities"].push_back({o.value, o.alpha});
  return json.dump(2);
}

namespace {

/// The shared baggage colour map over HU-like values: orange for organic / low density,
/// green for medium or mixed, blue for metal (the colours screeners know).
std::vector<TransferFunction::ColorPoint> baggageColors() {
  return {{-1000, 1.00f, 0.62f, 0.20f}, {-200, 1.00f, 0.62f, 0.20f}, {300, 0.95f, 0.55f, 0.15f},
          {800, 0.35f, 0.80f, 0.30f},   {1800, 0.25f, 0.75f, 0.30f}, {2300, 0.20f, 0.45f, 0.95f},
          {3100, 0.15f, 0.35f, 1.00f}};
}

/// Opacity curves from showing every density (0) to metal only (5): each raises the cut.
std::vector<TransferFunction::OpacityPoint> baggageOpacity(int preset) {
  switch (preset) {
    case 0: return {{-950, 0.0f}, {-700, 0.03f}, {0, 0.06f}, {800, 0.20f}, {2300, 0.6f}, {3100, 0.9f}};
    case 1: return {{-300, 0.0f}, {-100, 0.02f}, {300, 0.08f}, {1200, 0.30f}, {2300, 0.6f}, {3100, 0.9f}};
    case 2: return {{0, 0.0f}, {200, 0.05f}, {900, 0.25f}, {2300, 0.6f}, {3100, 0.9f}};
    case 3: return {{500, 0.0f}, {900, 0.15f}, {1600, 0.40f}, {2300, 0.7f}, {3100, 0.9f}};
    case 4: return {{1500, 0.0f}, {1900, 0.25f}, {2300, 0.7f}, {3100, 0.95f}};
    default: return {{2200, 0.0f}, {2400, 0.6f}, {3100, 1.0f}};
  }
}

}  // namespace

TransferFunction baggagePreset(double p) {
  if (!(p >= 0.0 && p <= 5.0)) throw Error("--preset " + std::to_string(p) + ": baggage presets run from 0 to 5");
  const int lo = std::min(4, int(std::floor(p)));
  const TransferFunction a(baggageColors(), baggageOpacity(lo));
  if (p == double(lo)) return a;
  return TransferFunction::blend(a, TransferFunction(baggageColors(), baggageOpacity(lo + 1)), float(p - lo));
}

TransferFunction ctPreset(const std::string& name) {
  if (name == "bone")
    return TransferFunction({{150, 0.9f, 0.75f, 0.6f}, {400, 1.0f, 0.95f, 0.85f}, {1500, 1.0f, 1.0f, 1.0f}},
                            {{150, 0.0f}, {300, 0.15f}, {700, 0.6f}, {1500, 0.9f}});
  if (name == "soft-tissue")
    return TransferFunction({{-200, 0.8f, 0.5f, 0.35f}, {40, 0.9f, 0.35f, 0.3f}, {300, 1.0f, 0.9f, 0.8f}},
                            {{-300, 0.0f}, {-100, 0.02f}, {60, 0.08f}, {300, 0.3f}, {1000, 0.6f}});
  if (name == "lung")
    return TransferFunction({{-950, 0.4f, 0.6f, 0.9f}, {-500, 0.9f, 0.7f, 0.6f}, {100, 1.0f, 0.9f, 0.8f}},
                            {{-950, 0.0f}, {-850, 0.05f}, {-500, 0.02f}, {-300, 0.0f}});
  throw Error("--tf ct:" + name + ": unknown CT preset (bone, soft-tissue, lung)");
}

TransferFunction densityPreset(float lo, float hi) {
  const float span = hi > lo ? hi - lo : 1.0f;
  auto at = [&](float f) { return lo + f * span; };
  return TransferFunction({{at(0.0f), 0.27f, 0.00f, 0.33f}, {at(0.25f), 0.23f, 0.32f, 0.55f},
                           {at(0.5f), 0.13f, 0.57f, 0.55f}, {at(0.75f), 0.37f, 0.79f, 0.38f},
                           {at(1.0f), 0.99f, 0.91f, 0.14f}},
                          {{at(0.02f), 0.0f}, {at(0.2f), 0.05f}, {at(1.0f), 0.6f}});
}

namespace {

bool isBaggage(const VolumeInfo& info) { return info.units == "HU" && info.modality == "baggage-CT"; }
bool isCt(const VolumeInfo& info) { return info.units == "HU" && !isBaggage(info); }
const std::vector<std::string> kCtPresets = {"bone", "soft-tissue", "lung"};
const std::vector<float> kDensityTops = {1.0f, 0.5f, 0.25f, 0.1f};  // of the value range

}  // namespace

ModalityPresets::ModalityPresets(const VolumeInfo& info) : info_(info) {
  if (isBaggage(info)) {
    names_ = {"all", "organic", "default", "dense", "metal+", "metal"};
    blends_ = true;
    opening_ = 2.0;
  } else if (isCt(info)) {
    names_ = kCtPresets;
    opening_ = 1.0;
  } else {
    for (float top : kDensityTops) {
      std::ostringstream s;
      s << "0.." << top << " of peak";
      names_.push_back(s.str());
    }
  }
}

TransferFunction ModalityPresets::at(double position) const {
  const double last = double(names_.size() - 1);
  const double p = std::clamp(std::isfinite(position) ? position : 0.0, 0.0, last);
  if (blends_) return baggagePreset(p);
  const std::size_t index = std::size_t(std::lround(p));
  if (isCt(info_)) return ctPreset(kCtPresets[index]);
  const float lo = info_.valueMin, hi = info_.valueMax;
  return densityPreset(lo, lo + kDensityTops[index] * (hi - lo));
}

TransferFunction namedTransferFunction(const std::string& name, std::optional<double> position, const VolumeInfo& info) {
  if (name == "auto") {
    const ModalityPresets presets(info);
    const double last = double(presets.names().size() - 1);
    if (position && !(*position >= 0.0 && *position <= last)) {
      std::ostringstream message;
      message << "--preset " << *position << ": this volume's presets are 0 .. " << last << " (";
      for (std::size_t k = 0; k < presets.names().size(); ++k) message << (k ? ", " : "") << presets.names()[k];
      message << ")";
      throw Error(message.str());
    }
    return presets.at(position.value_or(presets.opening()));
  }
  if (name == "baggage") return baggagePreset(position.value_or(2.0));
  if (name.rfind("ct:", 0) == 0) return ctPreset(name.substr(3));
  if (name == "density") return densityPreset(info.valueMin, info.valueMax);
  if (std::filesystem::path(name).extension() == ".json") return TransferFunction::load(name);
  throw Error("--tf " + name + ": unknown (auto, baggage, ct:bone, ct:soft-tissue, ct:lung, density or a .json file)");
}

}  // namespace voxlens
