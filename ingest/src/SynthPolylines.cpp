// The thesis' three polyline use-cases as deterministic synthetic sets, each with its hidden
// structure tagged: a vortex buried in a streamline bundle, an eight-shaped holding pattern
// among cruising trails, and a bridge-like bundle under a fan of terminal fibres.
#include <voxlens/ingest/Synth.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace voxlens {

using openvdb::Vec3d;
using openvdb::Vec3f;

namespace {

void checkCount(const char* what, int count, int lo, int hi) {
  if (count < lo || count > hi)
    throw Error(std::string(what) + ": " + std::to_string(count) + " is out of range [" + std::to_string(lo) + ", " +
                std::to_string(hi) + "]");
}

/// An empty set that says what it is and where its hidden structure lies.
PolylineSet describedSet(const std::string& source, const std::string& hidden, const std::string& lengthUnit = "mm") {
  PolylineSet set;
  set.source = source;
  set.lengthUnit = lengthUnit;
  set.attributes["hidden"] = "tag 1: " + hidden;
  return set;
}

}  // namespace

PolylineSet synthFlowLines(int lines) {
  checkCount("synthetic flow streamline count", lines, 100, 2'000'000);
  // A basin of 128 x 85 x 42 (the thesis' grid) with the flow along +x; a vortex of radius 8
  // sits at its centre. Bundle lines bend around it (potential flow past a sphere keeps them
  // out of it); vortex lines circle tightly inside it.
  const Vec3d size(128.0, 85.0, 42.0), centre = size * 0.5;
  const double vortexRadius = 8.0;
  std::mt19937 random(4595);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  PolylineSet set = describedSet("synthetic flow (" + std::to_string(lines) + " streamlines)",
                                 "a spherical vortex of radius 8 at the basin's centre (64, 42.5, 21)");
  const int vortexLines = std::max(10, lines / 32);
  // Streamlines from nearby seeds run together: the bundle lines come in stream bundles of 64,
  // seeded within about 1.5 of the bundle's seed and waving with it, with clear water between.
  std::normal_distribution<double> spread(0.0, 1.5);
  struct Bundle {
    double y, z, phase, amplitude;
  };
  std::vector<Bundle> bundles;
  std::vector<Vec3f> line;
  for (int n = 0; n < lines - vortexLines; ++n) {
    line.clear();
    if (n % 64 == 0)
      bundles.push_back({unit(random) * size.y(), unit(random) * size.z(), unit(random) * 2.0 * M_PI, 1.0 + 2.0 * unit(random)});
    const Bundle& bundle = bundles.back();
    const double y0 = std::clamp(bundle.y + spread(random), 0.0, size.y()), z0 = std::clamp(bundle.z + spread(random), 0.0, size.z());
    const double phase = bundle.phase + 0.2 * unit(random), amplitude = bundle.amplitude;
    const int points = 37;
    for (int k = 0; k < points; ++k) {
      const double x = size.x() * k / (points - 1);
      Vec3d p(x, y0 + amplitude * std::sin(2.0 * M_PI * x / 64.0 + phase), z0 + 0.5 * amplitude * std::cos(2.0 * M_PI * x / 48.0 + phase));
      // Pushed radially out of the vortex: a sphere of radius a displaces lines at distance
      // r to about (r^3 + a^3)^(1/3) across the flow.
      Vec3d across = p - centre;
      across.x() = 0.0;
      const double along = (p.x() - centre.x()) / (2.0 * vortexRadius);
      const double r = std::max(across.length(), 1e-3);
      const double pushed = std::cbrt(r * r * r + std::pow(1.3 * vortexRadius, 3) * std::exp(-along * along));
      p = Vec3d(p.x(), centre.y(), centre.z()) + across * (pushed / r);
      line.emplace_back(float(p.x()), float(std::clamp(p.y(), 0.0, size.y())), float(std::clamp(p.z(), 0.0, size.z())));
    }
    set.add(line, kContextLines);
  }
  for (int n = 0; n < vortexLines; ++n) {
    line.clear();
    // A tight helix about a random axis through the centre: slow, turning many times.
    Vec3d axis(unit(random) - 0.5, unit(random) - 0.5, unit(random) - 0.5);
    axis.normalize();
    Vec3d u = axis.cross(std::abs(axis.x()) < 0.9 ? Vec3d(1, 0, 0) : Vec3d(0, 1, 0));
    u.normalize();
    const Vec3d v = axis.cross(u);
    const double radius = vortexRadius * (0.3 + 0.6 * unit(random)), phase = unit(random) * 2.0 * M_PI;
    const double height = std::sqrt(std::max(0.0, vortexRadius * vortexRadius - radius * radius)) * (unit(random) * 2.0 - 1.0);
    const int points = 120, turns = 3;
    for (int k = 0; k < points; ++k) {
      const double angle = phase + 2.0 * M_PI * turns * k / (points - 1);
      const double drift = height * (1.0 - 2.0 * double(k) / (points - 1)) * 0.3;
      const Vec3d p = centre + u * (radius * std::cos(angle)) + v * (radius * std::sin(angle)) + axis * (height + drift);
      line.emplace_back(float(p.x()), float(p.y()), float(p.z()));
    }
    set.add(line, kHiddenLines);
  }
  return set;
}

PolylineSet synthFlightTrails(int trails) {
  checkCount("synthetic flight trail count", trails, 100, 1'000'000);
  // 800 km square, heights as the trajectory reader makes them (altitude in m x 10). Cruising
  // trails cross it at 30000..40000 ft on gently bent tracks; one aircraft flies an eight-shaped
  // holding pattern three times at 15000 ft near the centre, under the cruise levels.
  const double half = 400e3, scale = 10.0, feet = 0.3048;
  std::mt19937 random(1981);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  PolylineSet set = describedSet("synthetic flights (" + std::to_string(trails) + " trails)",
                                 "an eight-shaped holding pattern (two 25 km loops) at 15000 ft about (30 km, -20 km)", "m");
  set.attributes["height"] = "z = altitude in m x 10";
  std::vector<Vec3f> line;
  auto boundaryPoint = [&](double t) {  // t in [0, 4): around the square
    const double s = (t - std::floor(t)) * 2.0 * half - half;
    switch (int(t)) {
      case 0: return openvdb::Vec2d(s, -half);
      case 1: return openvdb::Vec2d(half, s);
      case 2: return openvdb::Vec2d(-s, half);
      default: return openvdb::Vec2d(-half, -s);
    }
  };
  // Aircraft fly airways: one airway per 10 trails, each trail within a few km of its axis at
  // a cruise level of its own, with open sky between the airways.
  struct Airway {
    openvdb::Vec2d a, b, normal;
    double bend;
  };
  std::vector<Airway> airways;
  std::normal_distribution<double> offset(0.0, 2e3);
  for (int n = 0; n < trails; ++n) {
    line.clear();
    if (n % 10 == 0) {
      const double t0 = unit(random) * 4.0;
      const double t1 = std::fmod(t0 + 1.0 + 2.0 * unit(random), 4.0);  // the exit is on another side
      Airway airway{boundaryPoint(t0), boundaryPoint(t1), {}, (unit(random) - 0.5) * 60e3};
      airway.normal = openvdb::Vec2d(airway.a.y() - airway.b.y(), airway.b.x() - airway.a.x());
      airway.normal.normalize();
      airways.push_back(airway);
    }
    const Airway& airway = airways.back();
    const double aside = offset(random);
    const openvdb::Vec2d a = airway.a + airway.normal * aside, b = airway.b + airway.normal * aside, normal = airway.normal;
    const double bend = airway.bend;
    const double level = (30000.0 + 1000.0 * std::floor(unit(random) * 11.0)) * feet * scale;
    const int points = 60;
    for (int k = 0; k < points; ++k) {
      const double s = double(k) / (points - 1);
      const openvdb::Vec2d p = a + (b - a) * s + normal * (bend * 4.0 * s * (1.0 - s));
      line.emplace_back(float(p.x()), float(p.y()), float(level));
    }
    set.add(line, kContextLines);
  }
  line.clear();
  const openvdb::Vec2d centre(30e3, -20e3);
  const double loop = 25e3, height = 15000.0 * feet * scale;
  for (int k = 0; k <= 3 * 400; ++k) {  // a lemniscate of Gerono, flown three times
    const double angle = 2.0 * M_PI * k / 400.0;
    line.emplace_back(float(centre.x() + 2.0 * loop * std::sin(angle)), float(centre.y() + loop * std::sin(2.0 * angle)),
                      float(height));
  }
  set.add(line, kHiddenLines);
  return set;
}

PolylineSet synthFibreTracts(int fibres, int pointsPerFibre) {
  checkCount("synthetic fibre count", fibres, 100, 10'000'000);
  checkCount("synthetic points per fibre", pointsPerFibre, 8, 1000);
  // RAS mm about the brain's centre (x left-right, y back-front, z up). The bridge: a compact
  // slab of fibres crossing left-right, 60 mm long front to back and 6 mm thick, arching to
  // 20 mm above the centre. The fan: terminal fibres from deep roots in each hemisphere, rising
  // around and over the bridge to a cortex 55..65 mm from the centre.
  std::mt19937 random(120593);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  PolylineSet set = describedSet("synthetic fibres (" + std::to_string(fibres) + " tracts)",
                                 "a bridge-like slab of fibres across x in [-35, 35] mm, y in [-30, 30], arching to z = 20");
  const int bridge = std::max(10, fibres / 8);
  std::vector<Vec3f> line;
  for (int n = 0; n < bridge; ++n) {
    line.clear();
    const double y = -30.0 + 60.0 * unit(random), dz = std::clamp(1.5 * normal(random), -3.0, 3.0);
    const double reach = 30.0 + 5.0 * unit(random);
    for (int k = 0; k < pointsPerFibre; ++k) {
      const double x = -reach + 2.0 * reach * k / (pointsPerFibre - 1);
      const double arch = 12.0 + 8.0 * std::cos(M_PI * x / (2.0 * reach));
      line.emplace_back(float(x), float(y), float(arch + dz));
    }
    set.add(line, kHiddenLines);
  }
  // Terminal fibres run in 160 fascicles, 80 a hemisphere, each of fibres from roots within
  // about 1.5 mm of its own to ends within about 3 mm of its own, with clear space between.
  struct Fascicle {
    Vec3d root, end, bow;
  };
  const int perFascicle = std::max(1, (fibres - bridge) / 160);
  std::vector<Fascicle> fascicles;  // the latest two: the left one, then the right one
  for (int n = bridge; n < fibres; ++n) {
    line.clear();
    if ((n - bridge) % (2 * perFascicle) == 0)
      for (const double side : {-1.0, 1.0}) {
        const Vec3d root(side * (6.0 + 26.0 * unit(random)), -50.0 + 100.0 * unit(random), -25.0 + 30.0 * unit(random));
        // Towards the cortex over the upper half: out on its own side, or up across the top.
        Vec3d direction(side * (1.3 * unit(random) - 0.3), 1.2 * (unit(random) - 0.5) + root.y() / 80.0, 0.3 + unit(random));
        direction.normalize();
        // Bowed upwards: the fibres rise over the bridge before they turn out.
        fascicles.push_back({root, direction * (55.0 + 10.0 * unit(random)), Vec3d(0.0, 0.0, 10.0 + 15.0 * unit(random))});
      }
    const Fascicle& fascicle = fascicles[fascicles.size() - 2 + std::size_t((n - bridge) % 2)];
    const Vec3d root = fascicle.root + Vec3d(normal(random), normal(random), normal(random)) * 1.5;
    const Vec3d end = fascicle.end + Vec3d(normal(random), normal(random), normal(random)) * 3.0;
    const Vec3d bow = fascicle.bow;
    for (int k = 0; k < pointsPerFibre; ++k) {
      const double s = double(k) / (pointsPerFibre - 1);
      const Vec3d p = root * (1.0 - s) + end * s + bow * (4.0 * s * (1.0 - s));
      line.emplace_back(float(p.x()), float(p.y()), float(p.z()));
    }
    set.add(line, kContextLines);
  }
  return set;
}

Volume synthDensity(const PolylineSet& set, const KdeOptions& options, const std::string& hiddenName,
                    const Progress& progress) {
  const KdeFrame frame = kdeFrame(set, options);
  const auto total = densityGrid(set, frame, options, progress);
  PolylineSet hidden;
  for (std::size_t i = 0; i < set.count(); ++i)
    if (!set.tags.empty() && set.tags[i] == kHiddenLines) hidden.add(std::vector<Vec3f>(set.begin(i), set.begin(i) + set.size(i)));

  // Ground truth: voxels where the hidden lines give at least half of the density, leaving out
  // the faint tails of their kernel (under 5% of their own peak).
  auto labels = openvdb::Int32Grid::create(0);
  labels->setName("labels");
  if (hidden.count() > 0) {
    const auto own = densityGrid(hidden, frame, options, {});
    float ownPeak = 0.0f;
    for (auto v = own->cbeginValueOn(); v; ++v) ownPeak = std::max(ownPeak, *v);
    auto label = labels->getAccessor();
    const auto totals = total->getConstAccessor();
    for (auto v = own->cbeginValueOn(); v; ++v)
      if (*v >= 0.05f * ownPeak && *v >= 0.5f * totals.getValue(v.getCoord())) label.setValueOn(v.getCoord(), kHiddenLines);
  }
  Volume volume = densityVolume(total, frame, set, options);
  labels->setTransform(volume.grid->transform().copy());
  volume.labels = labels;
  volume.labelNames = {{kHiddenLines, hiddenName}};
  return volume;
}

Volume synthPolylineVolume(const std::string& kind, int size, const Progress& progress) {
  KdeOptions options;
  options.resolution = size;
  // Trails and streamlines keep their width in the world: 1/128 of the extent, at least 2 voxels.
  if (kind == "flow") {
    options.radius = std::max(2.0, size / 128.0);
    return synthDensity(synthFlowLines(), options, "vortex", progress);
  }
  if (kind == "flights") {
    options.radius = std::max(2.0, size / 128.0);
    return synthDensity(synthFlightTrails(), options, "holding pattern", progress);
  }
  if (kind == "fibres") {
    options.radius = 15.0 * size / 512.0;
    return synthDensity(synthFibreTracts(), options, "bridge bundle", progress);
  }
  throw Error("synthetic polyline case '" + kind + "' is unknown (flow, flights, fibres)");
}

Volume synthVolume(const std::string& kind, int size, const Progress& progress) {
  if (kind == "baggage") return synthBaggage(size);
  if (kind == "chest") return synthChest(size);
  if (kind == "flow" || kind == "flights" || kind == "fibres") {
    if (size < 32 || size > 1024) throw Error("synth " + kind + " --size " + std::to_string(size) + ": must be in 32..1024");
    return synthPolylineVolume(kind, size, progress);
  }
  throw Error("synthetic case '" + kind + "' is unknown (baggage, chest, flow, flights, fibres)");
}

}  // namespace voxlens
