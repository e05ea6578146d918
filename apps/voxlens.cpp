// voxlens: one command-line tool, one subcommand per job. Each subcommand is a thin wrapper over
// the libraries; every error reaches the user as one line and a non-zero exit.
#include <voxlens/ingest/Density.h>
#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Nifti.h>
#include <voxlens/ingest/Polylines.h>
#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Editing.h>
#include <voxlens/render/Mesh.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/render/Simd.h>
#include <voxlens/render/Surface.h>
#include <voxlens/render/Slice.h>
#include <voxlens/sparse/Volume.h>

#include "ViewerWindow.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <openvdb/tools/Count.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <unistd.h>

#include <csignal>

namespace fs = std::filesystem;
using namespace voxlens;

namespace {

/// Refuses an output path that is one of the inputs: voxlens never writes over a scan.
void refuseOverwritingInput(const fs::path& output, const std::vector<fs::path>& inputs) {
  std::error_code ec;
  for (const auto& input : inputs)
    if (fs::exists(output, ec) && fs::equivalent(output, input, ec))
      throw errorAbout(output.string(), "is an input file; voxlens never writes over its input");
}

/// For outputs written only at the end of a session (the viewer's screenshot, state and events):
/// a folder that does not exist is said before the session starts, not after it.
void refuseMissingFolder(const fs::path& output) {
  const fs::path folder = output.has_parent_path() ? output.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) throw errorAbout(output.string(), "its folder " + folder.string() + " does not exist");
}

/// A rotation given as AZIMUTH ELEVATION degrees in the camera's frame (about its up, then its
/// right axis); none: identity.
openvdb::math::Quatd turnInView(const Camera& camera, const std::vector<double>& degrees) {
  if (degrees.empty()) return openvdb::math::Quatd::identity();
  const double toRadians = M_PI / 180.0;
  const openvdb::math::Quatd azimuth(camera.up(), degrees[0] * toRadians);
  const openvdb::math::Quatd elevation(camera.right(), degrees[1] * toRadians);
  return elevation * azimuth;
}

/// Why an isosurface came out empty, with the range the volume's values span.
std::string noSurfaceMessage(const Volume& volume, float iso) {
  std::ostringstream out;
  out << "empty mesh: no surface at iso-value " << iso << " (values span " << volume.info.valueMin << " .. "
      << volume.info.valueMax << " " << volume.info.units << ")";
  return out.str();
}

/// Set by Ctrl+C (SIGINT): long jobs stop at their next progress report, before any output is
/// written. A second Ctrl+C ends the process at once.
volatile std::sig_atomic_t interrupted = 0;

void onInterrupt(int) {
  if (interrupted) std::_Exit(130);
  interrupted = 1;
}

/// The progress of a long job: it ends the job when Ctrl+C was pressed, and draws a bar on
/// stderr when that is a terminal (and not quiet).
Progress progressBar(const std::string& label, bool quiet) {
  const bool draw = !quiet && ::isatty(STDERR_FILENO);
  return [label, draw](double fraction) {
    if (interrupted) throw Error(label + ": cancelled (Ctrl+C); nothing was written");
    if (!draw) return;
    const int width = 40, done = int(fraction * width);
    std::fprintf(stderr, "\r%s [%s%s] %3d%%", label.c_str(), std::string(size_t(done), '#').c_str(),
                 std::string(size_t(width - done), ' ').c_str(), int(fraction * 100));
    if (fraction >= 1.0) std::fprintf(stderr, "\n");
  };
}

std::string withThousands(std::uint64_t n) {
  std::string digits = std::to_string(n), out;
  for (size_t i = 0; i < digits.size(); ++i) {
    if (i && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

std::string mebibytes(double bytes) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << bytes / (1024.0 * 1024.0) << " MiB";
  return s.str();
}

/// A selection's facts as text or JSON, with the pick that started it.
void printSelection(const openvdb::Coord& voxel, float value, double depth, const SelectionFacts& f,
                    const std::string& units, bool json, std::ostream& out) {
  const openvdb::CoordBBox& b = f.boundsVoxels;
  if (json) {
    auto vec = [](const openvdb::Vec3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
    auto coord = [](const openvdb::Coord& c) { return nlohmann::json::array({c.x(), c.y(), c.z()}); };
    const nlohmann::json j = {
        {"pick", {{"voxel", coord(voxel)}, {"value", value}, {"depth_mm", depth}}},
        {"voxels", f.voxels},
        {"volume_mm3", f.volumeMm3},
        {"volume_ml", f.volumeMl()},
        {"units", units},
        {"min", f.min}, {"mean", f.mean}, {"max", f.max}, {"std", f.standardDeviation},
        {"bounds_voxels", {coord(b.min()), coord(b.max())}},
        {"bounds_mm", {vec(f.boundsMm.min()), vec(f.boundsMm.max())}},
        {"centroid_mm", vec(f.centroidMm)}};
    out << j.dump(2) << "\n";
    return;
  }
  out << std::setprecision(6);
  out << "pick       voxel " << voxel.x() << " " << voxel.y() << " " << voxel.z() << ", value " << value << " " << units
      << ", depth " << depth << " mm\n";
  out << "voxels     " << withThousands(f.voxels) << "\n";
  out << "volume     " << f.volumeMm3 << " mm^3 (" << f.volumeMl() << " ml)\n";
  out << "values     min " << f.min << ", mean " << f.mean << ", max " << f.max << ", std " << f.standardDeviation << " "
      << units << "\n";
  out << "bounds     voxels " << b.min() << " .. " << b.max() << ", mm " << f.boundsMm.min() << " .. " << f.boundsMm.max() << "\n";
  out << "centroid   " << f.centroidMm << " mm\n";
}

/// How `ingest --kde` reads polylines (streamlines, tracts, trajectories) and estimates their density.
struct PolylineIngestOptions {
  bool kde = false;
  KdeOptions kde_;
  std::string kernel = "gaussian", normalise = "count", weight = "length";
  double minLength = 0.0;
  std::vector<double> bbox;
  std::vector<std::string> timeWindow, fields;
  PolylineReadOptions read;

  void addTo(CLI::App* cmd) {
    cmd->add_flag("--kde", kde, "polylines to a density volume (implied for .trk .tck .trx .vtp .csv .json; needed for .vtk lines or flow fields)");
    cmd->add_option("--resolution", kde_.resolution, "KDE: voxels along the longest side")->capture_default_str();
    cmd->add_option("--radius", kde_.radius, "KDE: kernel radius in voxels")->capture_default_str();
    cmd->add_option("--kernel", kernel, "KDE: gaussian | epanechnikov")->check(CLI::IsMember({"gaussian", "epanechnikov"}))->capture_default_str();
    cmd->add_option("--normalise", normalise, "KDE: count (weight per voxel) | peak (maximum 1)")->check(CLI::IsMember({"count", "peak"}))->capture_default_str();
    cmd->add_option("--weight", weight, "KDE: length (by segment length) | segments (each segment 1)")->check(CLI::IsMember({"length", "segments"}))->capture_default_str();
    cmd->add_option("--min-length", minLength, "polylines: drop those shorter than this (their units)");
    cmd->add_option("--bbox", bbox, "polylines: keep those inside X0 Y0 Z0 X1 Y1 Z1")->expected(6);
    cmd->add_option("--time-window", timeWindow, "trajectories: keep reports between FROM TO (epoch seconds or ISO 8601 UTC)")->expected(2);
    cmd->add_option("--field", fields, "trajectories: NAME=COLUMN for timestamp, id, callsign, latitude, longitude, altitude");
    cmd->add_option("--max-gap", read.trajectories.maxGapSeconds, "trajectories: seconds of silence that start a new flight")->capture_default_str();
    cmd->add_option("--altitude-scale", read.trajectories.altitudeScale, "trajectories: height multiplier")->capture_default_str();
    cmd->add_option("--seeds", read.seeding.seeds, "flow fields: streamlines to trace")->capture_default_str();
    cmd->add_option("--random-seed", read.seeding.randomSeed, "flow fields: seed of the pseudo-random seeding")->capture_default_str();
  }

  /// Polyline files are density jobs without --kde (and so is a PLOT3D pair: see isPlot3d).
  bool appliesTo(const std::vector<fs::path>& inputs) const { return kde || (inputs.size() == 1 && isPolylineFile(inputs[0])); }
  /// A PLOT3D grid and its solution (the grid's layout is checked by a trial read: asked once).
  static bool isPlot3d(const std::vector<fs::path>& inputs) { return inputs.size() == 2 && isPlot3dGrid(inputs[0]); }

  KdeOptions kdeOptions() const {
    KdeOptions k = kde_;
    k.kernel = kernel == "epanechnikov" ? Kernel::Epanechnikov : Kernel::Gaussian;
    k.normalisation = normalise == "peak" ? Normalisation::Peak : Normalisation::Count;
    k.weightByLength = weight == "length";
    return k;
  }

  PolylineReadOptions readOptions() const {
    PolylineReadOptions r = read;
    TrajectoryOptions& t = r.trajectories;
    for (const auto& field : fields) {
      const auto eq = field.find('=');
      const std::string name = field.substr(0, eq), column = eq == std::string::npos ? "" : field.substr(eq + 1);
      std::string* target = name == "timestamp" ? &t.timestamp : name == "id" ? &t.id : name == "callsign" ? &t.callsign
                          : name == "latitude" ? &t.latitude : name == "longitude" ? &t.longitude
                          : name == "altitude" ? &t.altitude : nullptr;
      if (!target || eq == std::string::npos)
        throw Error("--field " + field + ": expected NAME=COLUMN with NAME one of timestamp, id, callsign, latitude, longitude, altitude");
      *target = column;
    }
    if (!timeWindow.empty()) {
      const double from = parseTime(timeWindow[0]), to = parseTime(timeWindow[1]);
      if (std::isnan(from) || std::isnan(to) || from > to)
        throw Error("--time-window " + timeWindow[0] + " " + timeWindow[1] + ": expected FROM <= TO as epoch seconds or ISO 8601 times");
      t.timeWindow = std::make_pair(from, to);
    }
    return r;
  }

  PolylineFilter filter() const {
    PolylineFilter f;
    f.minLength = minLength;
    if (!bbox.empty()) f.bounds = openvdb::BBoxd(openvdb::Vec3d(bbox[0], bbox[1], bbox[2]), openvdb::Vec3d(bbox[3], bbox[4], bbox[5]));
    return f;
  }
};

/// What a view shows, shared by the commands that render or query one (render, select): image
/// size, transfer function, camera, sampling, and which voxels it hides or shows alone.
struct ViewOptions {
  std::string size = "1280x720", tf = "baggage", shading = "on", view;
  double preset = 2.0, azimuth = 0.0, elevation = 0.0, zoom = 1.0, step = 0.5;
  CLI::Option *azimuthOption = nullptr, *elevationOption = nullptr;  // given, or the opening view's own
  fs::path camera;
  bool jitter = false;
  std::vector<fs::path> hide, only;

  void addTo(CLI::App* cmd) {
    cmd->add_option("--size", size, "WIDTHxHEIGHT")->capture_default_str();
    cmd->add_option("--tf", tf, "baggage | ct:bone | ct:soft-tissue | ct:lung | density | FILE.json")->capture_default_str();
    cmd->add_option("--preset", preset, "baggage preset position 0..5 (fractions blend)")->capture_default_str();
    cmd->add_option("--camera", camera, "camera JSON (instead of view/azimuth/elevation/zoom)");
    cmd->add_option("--view", view, "anterior|posterior|left|right|superior|inferior: a patient view "
                                    "(scans in a patient frame open anterior, head up)");
    azimuthOption = cmd->add_option("--azimuth", azimuth, "degrees about the vertical (default 30; 0 from a patient view)");
    elevationOption = cmd->add_option("--elevation", elevation, "degrees above the horizon (default 20; 0 from a patient view)");
    cmd->add_option("--zoom", zoom, "> 1 moves closer")->capture_default_str();
    cmd->add_option("--step", step, "sample step in voxels (of the shortest voxel edge, in every direction)")->capture_default_str();
    cmd->add_option("--shading", shading, "on|off")->check(CLI::IsMember({"on", "off"}))->capture_default_str();
    cmd->add_flag("--jitter", jitter, "jitter each ray's first sample");
    cmd->add_option("--hide", hide, "selection .vdb files whose voxels the view leaves out (erased)");
    cmd->add_option("--only", only, "selection .vdb files: the view shows only their voxels (isolate)");
  }

  RenderSettings settings() const {
    RenderSettings s;
    int width = 0, height = 0;
    char x = 0;
    std::istringstream in(size);
    if (!(in >> width >> x >> height) || x != 'x' || !in.eof())
      throw Error("--size " + size + ": expected WIDTHxHEIGHT, e.g. 1280x720");
    s.width = width;
    s.height = height;
    s.step = step;
    s.shading.enabled = shading == "on";
    s.jitter = jitter;
    validateRenderSettings(s);
    return s;
  }

  TransferFunction transferFunction(const Volume& volume) const {
    return namedTransferFunction(tf, preset, volume.info.valueMin, volume.info.valueMax);
  }

  Camera makeCamera(const Raycaster& raycaster, const VolumeInfo& info) const {
    if (!camera.empty()) return Camera::load(camera);
    const auto given = [](const CLI::Option* option, double value) {
      return option->count() ? std::optional<double>(value) : std::nullopt;
    };
    return Camera::opening(raycaster.worldBounds(), info.frame, view, given(azimuthOption, azimuth),
                           given(elevationOption, elevation), zoom);
  }

  /// The voxels --hide leaves out (a fresh mask, empty without --hide).
  openvdb::MaskGrid::Ptr hidden() const { return readMaskUnion(hide); }
  /// What --only keeps (none without --only), less what --hide leaves out.
  openvdb::MaskGrid::Ptr kept() const {
    if (only.empty()) return nullptr;
    auto mask = readMaskUnion(only);
    mask->topologyDifference(*hidden());
    return mask;
  }
  std::vector<fs::path> inputs() const {
    std::vector<fs::path> all = hide;
    all.insert(all.end(), only.begin(), only.end());
    return all;
  }
};

void printInfo(const fs::path& path, std::ostream& out) {
  const auto grids = listGrids(path);
  const Volume volume = readVolume(path);
  const VolumeInfo& info = volume.info;
  const auto& tree = volume.grid->tree();
  const double total = double(info.dims.x()) * info.dims.y() * info.dims.z();
  out << std::setprecision(6);
  out << "file       " << path.string() << " (" << mebibytes(double(fs::file_size(path))) << " on disk)\n";
  out << "grids      ";
  for (size_t i = 0; i < grids.size(); ++i) out << (i ? ", " : "") << grids[i].first << " [" << grids[i].second << "]";
  out << "\n";
  out << "dims       " << info.dims.x() << " x " << info.dims.y() << " x " << info.dims.z() << " voxels\n";
  const auto lengthUnit = info.attributes.find("length_unit");
  const std::string unit = lengthUnit == info.attributes.end() ? "mm" : lengthUnit->second;
  out << "spacing    " << info.spacing.x() << " x " << info.spacing.y() << " x " << info.spacing.z()
      << " " << unit << " (extent " << info.spacing.x() * info.dims.x() << " x " << info.spacing.y() * info.dims.y() << " x "
      << info.spacing.z() * info.dims.z() << " " << unit << ")\n";
  out << "origin     " << info.origin.x() << " " << info.origin.y() << " " << info.origin.z() << " " << unit << "\n";
  out << "axes       i (" << info.orientation[0][0] << " " << info.orientation[1][0] << " " << info.orientation[2][0]
      << "), j (" << info.orientation[0][1] << " " << info.orientation[1][1] << " " << info.orientation[2][1]
      << "), k (" << info.orientation[0][2] << " " << info.orientation[1][2] << " " << info.orientation[2][2] << ")\n";
  out << "frame      " << (info.frame.empty() ? "none stated (world = the scan's own axes)" : info.frame + " (patient)") << "\n";
  out << "modality   " << info.modality << ", values in " << info.units << "\n";
  out << "source     " << info.source << "\n";
  for (const auto& [name, value] : info.attributes) out << std::left << std::setw(10) << name << " " << value << "\n" << std::right;
  const std::uint64_t active = tree.activeVoxelCount();
  out << "active     " << withThousands(active) << " voxels (" << std::setprecision(3)
      << (total > 0 ? 100.0 * double(active) / total : 0.0) << "% of " << withThousands(std::uint64_t(total))
      << "), " << withThousands(tree.leafCount()) << " leaf blocks, " << withThousands(tree.activeTileCount())
      << " active tiles\n" << std::setprecision(6);
  out << "memory     " << mebibytes(double(volume.grid->memUsage())) << " in RAM (dense float would be "
      << mebibytes(total * 4.0) << ")\n";
  out << "values     " << info.valueMin << " .. " << info.valueMax << " " << info.units << " (air threshold "
      << info.threshold << ", background " << info.background << ")\n";
  const Histogram& h = info.histogram;
  if (!h.counts.empty()) {
    out << "histogram  " << h.counts.size() << " bins over " << h.lo << " .. " << h.hi << "; percentiles 1/50/99: "
        << h.quantile(0.01) << " / " << h.quantile(0.5) << " / " << h.quantile(0.99) << "\n";
    // An 8-bin summary, as in the data manifest.
    const size_t group = (h.counts.size() + 7) / 8;
    out << "           8 bins:";
    for (size_t b = 0; b < h.counts.size(); b += group) {
      std::uint64_t sum = 0;
      for (size_t i = b; i < std::min(h.counts.size(), b + group); ++i) sum += h.counts[i];
      out << " " << sum;
    }
    out << "\n";
  }
  if (volume.labels) {
    out << "labels     " << volume.labelNames.size() << " objects:";
    for (const auto& [id, name] : volume.labelNames) out << " " << id << "=" << name << (id == volume.labelNames.rbegin()->first ? "" : ",");
    out << "\n";
  }
}

}  // namespace

/// The raycast kernel's SIMD targets (voxlens info --system).
void printSystem(std::ostream& out) {
  std::string targets;
  for (const std::string& t : simdTargets()) targets += (targets.empty() ? "" : ", ") + t;
  const std::string inUse = simdTarget();  // before any output: VOXLENS_SIMD may name no target
  const int lanes = simdLanes();
  out << "voxlens " << VOXLENS_VERSION << "\n"
      << "raycast kernel: " << inUse << " (" << lanes << " rays per vector)\n"
      << "targets this build and processor run: " << targets << " (VOXLENS_SIMD=NAME forces one)\n";
}

int main(int argc, char** argv) {
  std::signal(SIGINT, onInterrupt);
  CLI::App app{"voxlens: explore volumetric scans without being blinded by occlusion"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("voxlens ") + VOXLENS_VERSION);

  // voxlens ingest
  auto* ingestCmd = app.add_subcommand("ingest", "Turn a scan (raw, MHD, NRRD, VTK, DICOM) into a sparse .vdb");
  std::vector<fs::path> inputs;
  fs::path output;
  std::vector<int> dims;
  std::string typeName = "u8", endianName = "little";
  std::uint64_t headerBytes = 0;
  std::vector<double> spacing{1.0, 1.0, 1.0};
  std::optional<float> threshold;
  DicomOptions dicom;
  bool quiet = false;
  ingestCmd->add_option("inputs", inputs, "scan file(s) or DICOM folder(s)")->required();
  ingestCmd->add_option("-o,--output", output, "output .vdb")->required();
  ingestCmd->add_option("--dims", dims, "raw: voxels along x y z")->expected(3);
  ingestCmd->add_option("--type", typeName, "raw: u8|i8|u16|i16|u32|i32|f32|f64")->capture_default_str();
  ingestCmd->add_option("--endian", endianName, "raw: little|big")->check(CLI::IsMember({"little", "big"}))->capture_default_str();
  ingestCmd->add_option("--header-bytes", headerBytes, "raw: bytes to skip before the voxels");
  ingestCmd->add_option("--spacing", spacing, "raw: voxel size in mm along x y z")->expected(3);
  ingestCmd->add_option("--threshold", threshold, "air cut: voxels above it are active (default from the histogram)");
  ingestCmd->add_option("--series", dicom.series, "DICOM: series number (from the listing) or SeriesInstanceUID");
  ingestCmd->add_flag("--resample", dicom.resample, "DICOM: resample non-uniform slice spacing to uniform");
  int frame = 0;
  ingestCmd->add_option("--frame", frame, "NIfTI: the volume of a 4D file (0: the first)")->capture_default_str();
  ingestCmd->add_flag("-q,--quiet", quiet, "no progress bar, no warnings, no facts printed");
  PolylineIngestOptions polylines;
  polylines.addTo(ingestCmd);

  // voxlens info
  auto* infoCmd = app.add_subcommand("info", "Print the facts of a .vdb volume, or of this machine (--system)");
  fs::path infoPath;
  bool systemInfo = false;
  auto* infoFile = infoCmd->add_option("file", infoPath, ".vdb file");
  infoCmd->add_flag("--system", systemInfo, "the raycast kernel's SIMD targets on this machine, and the one in use")
      ->excludes(infoFile);

  // voxlens synth baggage|chest
  auto* synthCmd = app.add_subcommand("synth", "Make a deterministic synthetic volume with ground-truth labels");
  std::string synthKind;
  int synthSize = 256;
  fs::path synthOut;
  synthCmd->add_option("kind", synthKind, "baggage | chest (scans) | flow | flights | fibres (polyline densities)")
      ->required()->check(CLI::IsMember({"baggage", "chest", "flow", "flights", "fibres"}));
  synthCmd->add_option("--size", synthSize, "voxels along each side (the longest side for polyline densities)")
      ->check(CLI::IsMember({128, 256, 512, 1024}))->capture_default_str();
  synthCmd->add_option("-o,--output", synthOut, "output .vdb")->required();

  // voxlens view
  auto* viewCmd = app.add_subcommand("view", "The interactive lens viewer (a window; under xvfb-run without a display)");
  ViewerOptions viewer;
  std::string viewSize = "1280x720";
  viewCmd->add_option("file", viewer.file, ".vdb volume, a scan ingest reads, or a saved FILE.voxlens.json session")->required();
  viewCmd->add_option("--size", viewSize, "main view WIDTHxHEIGHT")->capture_default_str();
  viewCmd->add_option("--replay", viewer.replay, "replay the input events of a JSON script");
  viewCmd->add_option("--record", viewer.record, "save this session's input events as a JSON script");
  viewCmd->add_option("--screenshot", viewer.screenshot, "PNG of the window at the first full frame (after any replay)");
  viewCmd->add_option("--state", viewer.stateOut, "JSON of the session state at exit");
  viewCmd->add_flag("--exit-after", viewer.exitAfter, "leave at the first full frame (after any replay and screenshot)");
  bool freshSession = false;
  viewCmd->add_flag("--fresh", freshSession, "neither reopen nor save the session beside the data");
  viewCmd->add_option("--view", viewer.view, "anterior|posterior|left|right|superior|inferior: the opening view of a patient "
                                             "(scans in a patient frame open anterior, head up; a reopened session keeps its own)");

  // voxlens render
  auto* renderCmd = app.add_subcommand("render", "Direct volume rendering of a .vdb to a PNG");
  fs::path renderIn, renderOut, bestViewOf;
  ViewOptions renderView;
  double eyeSeparation = 0.0;
  bool stereo = false;
  std::vector<fs::path> brushFiles;
  renderCmd->add_option("input", renderIn, ".vdb volume")->required();
  renderCmd->add_option("-o,--output", renderOut, "output .png (with --turntable: a folder for the frames)")->required();
  renderView.addTo(renderCmd);
  renderCmd->add_option("--brush", brushFiles, "brush stroke .json files, applied in order (range, magic or restore)");
  renderCmd->add_option("--best-view", bestViewOf, "a selection .vdb: render from the viewpoint that shows it best");
  renderCmd->add_flag("--stereo", stereo, "side-by-side stereo pair");
  renderCmd->add_option("--eye-separation", eyeSeparation, "stereo eye separation in mm (default 1/30 of the view distance)");
  int turntable = 0;
  renderCmd->add_option("--turntable", turntable, "N frames of a full turn about the volume's centre and its vertical (the world axis nearest the view's up), "
                                                  "to -o FOLDER as frame-000.png ...; --auto chooses each frame's lens depth")
      ->check(CLI::Range(1, 3600));
  std::vector<double> lensCenter, lensAxis, lensLight;
  LensParams lens, lensBase;  // lensBase: as given, before --auto chose t_min and beta
  bool lensAuto = false;
  std::string localLight = "on", localOpacity = "on";
  double animFrame = -1.0, animDuration = 0.8;
  const std::string lensGroup = "Obstruction-free lens";
  renderCmd->add_option("--lens", lensCenter, "lens centre FX FY in pixels")->expected(2)->group(lensGroup);
  renderCmd->add_option("--radius", lens.radius, "lens radius in pixels")->capture_default_str()->group(lensGroup);
  renderCmd->add_option("--alpha", lens.alpha, "gathering in [0, 1]: 0 all rays follow the lens axis, 1 straight")->capture_default_str()->group(lensGroup);
  auto* betaOpt = renderCmd->add_option("--beta", lens.beta, "scattering past t_min: rim rays spread beta per unit depth")->capture_default_str()->group(lensGroup);
  auto* tminOpt = renderCmd->add_option("--tmin", lens.tMin, "depth (mm from the eye along the lens axis) where rays fan out")->group(lensGroup);
  renderCmd->add_flag("--auto", lensAuto, "choose t_min and beta from the data at the lens centre")->excludes(betaOpt, tminOpt)->group(lensGroup);
  renderCmd->add_option("--lens-axis", lensAxis, "turn the fan about the focus point: AZIMUTH ELEVATION degrees")->expected(2)->group(lensGroup);
  renderCmd->add_option("--lens-light", lensLight, "turn the local light: AZIMUTH ELEVATION degrees")->expected(2)->group(lensGroup);
  renderCmd->add_option("--local-light", localLight, "on|off: specular and light vector vary in the focus sphere")->check(CLI::IsMember({"on", "off"}))->capture_default_str()->group(lensGroup);
  renderCmd->add_option("--local-opacity", localOpacity, "on|off: a Gaussian opacity pulse at the focus density")->check(CLI::IsMember({"on", "off"}))->capture_default_str()->group(lensGroup);
  renderCmd->add_option("--anim-frame", animFrame, "render the lens T seconds into its opening animation")->group(lensGroup);
  float surfaceIso = 0.0f;
  bool surfaceOnly = false;
  auto* surfaceOpt = renderCmd->add_option("--surface", surfaceIso, "also draw the isosurface at this value (Embree), volume rays stop at it");
  renderCmd->add_flag("--surface-only", surfaceOnly, "draw the isosurface alone")->needs(surfaceOpt);
  renderCmd->add_option("--anim-duration", animDuration, "seconds the opening animation lasts")->capture_default_str()->group(lensGroup);

  // voxlens slice
  auto* sliceCmd = app.add_subcommand("slice", "A 2D slice of a .vdb with window/level, to a PNG");
  fs::path sliceIn, sliceOut;
  std::string axisName = "axial";
  int sliceIndex = -1;
  std::vector<double> point, normal;
  WindowLevel windowLevel;
  sliceCmd->add_option("input", sliceIn, ".vdb volume")->required();
  sliceCmd->add_option("-o,--output", sliceOut, "output .png")->required();
  sliceCmd->add_option("--axis", axisName, "axial|coronal|sagittal")->capture_default_str();
  sliceCmd->add_option("--index", sliceIndex, "slice number along the axis (default: the middle)");
  sliceCmd->add_option("--point", point, "oblique plane: a world point (mm)")->expected(3);
  sliceCmd->add_option("--normal", normal, "oblique plane: its normal")->expected(3);
  auto* windowOption = sliceCmd->add_option("--window", windowLevel.window, "window width (default: 400 for CT in HU, else the 1st..99th percentile)");
  auto* levelOption = sliceCmd->add_option("--level", windowLevel.level, "window centre (default: 40 for CT in HU, else the percentiles' middle)");

  // voxlens mesh
  auto* meshCmd = app.add_subcommand("mesh", "Marching-cubes isosurface of a .vdb to a mesh file");
  fs::path meshIn, meshOut, meshMask;
  float meshIso = 0.0f;
  std::vector<int> meshRegion;
  meshCmd->add_option("input", meshIn, ".vdb volume")->required();
  meshCmd->add_option("--iso", meshIso, "iso-value, in the volume's units")->required();
  meshCmd->add_option("--mask", meshMask, "a .vdb selection: only the object under its active voxels");
  meshCmd->add_option("--region", meshRegion, "index box X0 Y0 Z0 X1 Y1 Z1")->expected(6);
  bool meshClose = false;
  meshCmd->add_flag("--close", meshClose, "cap the surface where objects meet the scan's faces (for printing); by default it ends open there, as VTK's");
  meshCmd->add_option("-o,--output", meshOut, "output .ply | .obj | .stl | .vtp")->required();

  // voxlens select
  auto* selectCmd = app.add_subcommand("select", "Pick the object a pixel shows, grow it, and write it as a selection");
  fs::path selectIn, selectOut;
  ViewOptions selectView;
  std::vector<double> pixel;
  bool selectJson = false;
  std::optional<float> maxGradient, tolerance;
  int separate = 1;
  selectCmd->add_option("input", selectIn, ".vdb volume")->required();
  selectCmd->add_option("--pixel", pixel, "X Y in pixels of the view (--size)")->expected(2)->required();
  selectCmd->add_option("-o,--output", selectOut,
                        "output .vdb (the values under the selection, and its mask), or .nii/.nii.gz (a label map on the scan's grid)")
      ->required();
  selectView.addTo(selectCmd);
  selectCmd->add_option("--max-gradient", maxGradient, "largest value step between neighbours (default 2.5% of the value range)");
  selectCmd->add_option("--tolerance", tolerance, "largest distance from the picked value (default 2.5% of the value range)");
  selectCmd->add_option("--separate", separate, "erosion steps that split touching objects of one density (0: off)")->capture_default_str();
  selectCmd->add_flag("--json", selectJson, "print the facts as JSON");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  try {
    const bool plot3d = *ingestCmd && PolylineIngestOptions::isPlot3d(inputs);
    if (*ingestCmd && (plot3d || polylines.appliesTo(inputs))) {
      if (inputs.size() != 1 && !plot3d)
        throw Error("ingest --kde reads one polyline file (or a PLOT3D grid and its Q file), " + std::to_string(inputs.size()) + " were given");
      refuseOverwritingInput(output, inputs);
      PolylineReadOptions readOptions = polylines.readOptions();
      readOptions.seeding.progress = progressBar("tracing", quiet);
      PolylineSet set = plot3d ? withoutOutlierPoints(readPlot3dFlow(inputs[0], inputs[1], readOptions.seeding))
                               : readPolylines(inputs[0], readOptions);
      if (polylines.minLength > 0.0 || !polylines.bbox.empty()) set = filterPolylines(set, polylines.filter());
      if (set.count() == 0) throw errorAbout(inputs[0].string(), "no polyline is left after --min-length / --bbox");
      const Volume volume = densityVolume(set, polylines.kdeOptions(), progressBar("density", quiet));
      writeVolume(volume, output);
      if (!quiet) printInfo(output, std::cout);
    } else if (*ingestCmd) {
      ScanOptions options;
      options.dicom = dicom;
      options.frame = frame;
      options.progress = progressBar("reading", quiet);
      options.warn = stderrWarnings(quiet);
      if (!dims.empty()) {
        RawLayout raw;
        raw.dims = openvdb::Coord(dims[0], dims[1], dims[2]);
        raw.type = parseScalarType(typeName);
        raw.endian = endianName == "big" ? Endian::Big : Endian::Little;
        raw.headerBytes = headerBytes;
        raw.spacing = openvdb::Vec3d(spacing[0], spacing[1], spacing[2]);
        options.raw = raw;
      }
      refuseOverwritingInput(output, inputs);
      Scan scan;
      try {
        scan = readScan(inputs, options);
      } catch (const DicomSeriesChoice& choice) {
        std::cerr << "series found:\n";
        for (size_t i = 0; i < choice.series.size(); ++i) {
          const auto& s = choice.series[i];
          std::cerr << "  " << i + 1 << ": " << s.slices << " slices " << s.columns << "x" << s.rows << " "
                    << s.modality << " \"" << s.description << "\" " << s.uid << "\n";
        }
        throw;
      }
      const Volume volume = ingest(scan, threshold);
      writeVolume(volume, output);
      if (!quiet) printInfo(output, std::cout);
    } else if (*viewCmd) {
      int width = 0, height = 0;
      char x = 0;
      std::istringstream in(viewSize);
      if (!(in >> width >> x >> height) || x != 'x') throw Error("--size " + viewSize + ": expected WIDTHxHEIGHT");
      viewer.width = width;
      viewer.height = height;
      viewer.sessions = !freshSession;
      if (freshSession && isSessionFile(viewer.file))
        throw Error(viewer.file.string() + ": a saved session cannot be opened --fresh; open its scan to start afresh");
      std::vector<fs::path> viewInputs{viewer.file};
      if (!viewer.replay.empty()) viewInputs.push_back(viewer.replay);
      for (const fs::path& out : {viewer.screenshot, viewer.stateOut, viewer.record})
        if (!out.empty()) {
          refuseOverwritingInput(out, viewInputs);
          refuseMissingFolder(out);
        }
      return runViewer(viewer);
    } else if (*infoCmd) {
      if (systemInfo) {
        printSystem(std::cout);
      } else {
        if (infoPath.empty()) throw Error("info: give a .vdb file, or --system");
        printInfo(infoPath, std::cout);
      }
    } else if (*renderCmd) {
      if (turntable > 0 && renderOut.extension() == ".png")
        throw Error("--turntable writes " + std::to_string(turntable) + " frames into a folder: give -o FOLDER, not " + renderOut.string());
      RenderSettings settings = renderView.settings();
      std::vector<fs::path> renderInputs = renderView.inputs();
      renderInputs.push_back(renderIn);
      if (!bestViewOf.empty()) renderInputs.push_back(bestViewOf);
      refuseOverwritingInput(renderOut, renderInputs);
      const Volume volume = readVolume(renderIn);
      const TransferFunction tf = renderView.transferFunction(volume);
      Raycaster raycaster(volume);
      raycaster.setTransferFunction(tf);
      Camera camera = renderView.makeCamera(raycaster, volume.info);
      // The view's voxels: --hide and brush strokes leave voxels out, --only keeps some alone.
      const openvdb::MaskGrid::Ptr kept = renderView.kept();
      openvdb::MaskGrid::Ptr removed = renderView.hidden();
      for (const auto& file : brushFiles) {
        if (kept) throw Error("--brush works on the main view; it cannot be combined with --only");
        const BrushStroke stroke = BrushStroke::load(file);
        const auto changed = brushStroke(raycaster, camera, settings, *removed, stroke);
        if (stroke.mode == BrushMode::Restore) removed->topologyDifference(*changed);
        else removed->topologyUnion(*changed);
        std::cout << file.string() << ": " << (stroke.mode == BrushMode::Restore ? "restored " : "removed ")
                  << withThousands(changed->activeVoxelCount()) << " voxels\n";
      }
      settings.view = kept ? VoxelView{kept.get(), true} : VoxelView{removed.get(), false};
      if (!bestViewOf.empty()) {
        const auto selection = readMask(bestViewOf);
        const std::vector<Viewpoint> ranked = rankViewpoints(raycaster, *selection, camera, settings, 26, 64, progressBar("best view", false));
        const auto current = std::find_if(ranked.begin(), ranked.end(), [&](const Viewpoint& v) {
          return (v.direction + camera.forward()).length() < 1e-9;
        });
        const openvdb::Vec3d& d = ranked.front().direction;
        std::cout << std::setprecision(3) << "best view: from direction (" << d.x() << ", " << d.y() << ", " << d.z()
                  << "), " << ranked.front().visiblePixels << " of " << 64 * 64 << " pixels show the selection first ("
                  << current->visiblePixels << " from the current direction)\n";
        camera = ranked.front().camera;
      }
      if (!lensCenter.empty()) {
        lens.center = openvdb::Vec2d(lensCenter[0], lensCenter[1]);
        lens.localLighting = localLight == "on";
        lens.localOpacity = localOpacity == "on";
        lens.axisRotation = turnInView(camera, lensAxis);
        lens.lightRotation = turnInView(camera, lensLight);
        lensBase = lens;
        if (lensAuto) lens = autoLens(raycaster, camera, settings, lens.center, lens);
        else if (tminOpt->count() == 0) throw Error("--lens needs --tmin (or --auto to choose it from the data)");
        std::cout << std::setprecision(4) << "lens: centre " << lens.center.x() << " " << lens.center.y() << ", radius "
                  << lens.radius << " px, alpha " << lens.alpha << ", beta " << lens.beta << ", tmin " << lens.tMin
                  << " mm\n";
        if (animFrame >= 0.0) lens = lensAnimationFrame(lens, animFrame, animDuration);
        settings.lens = lens;
      } else if (lensAuto || animFrame >= 0.0 || tminOpt->count() > 0) {
        throw Error("lens options need --lens FX FY");
      }
      std::optional<Mesh> mesh;
      std::optional<SurfaceRenderer> surface;
      if (surfaceOpt->count() > 0) {
        if (settings.lens) throw Error("--surface cannot be combined with --lens yet");
        mesh = extractIsosurface(*volume.grid, surfaceIso);
        if (mesh->triangles.empty()) throw Error(noSurfaceMessage(volume, surfaceIso));
        surface.emplace(*mesh);
      }
      // One view: the volume, the surface alone, or the volume drawn into the surface.
      const auto view = [&](const Camera& eye) {
        if (!surface) return raycaster.render(eye, settings);
        const Rgba colour = tf.evaluate(surfaceIso);
        const Image layer = surface->render(eye, settings, Rgba{colour.r, colour.g, colour.b, 1.0f});
        if (surfaceOnly) return layer;
        RenderSettings hybrid = settings;
        hybrid.behind = &layer;
        return raycaster.render(eye, hybrid);
      };
      // A frame from a camera: mono or a stereo pair.
      const auto frame = [&](const Camera& eye) {
        if (!stereo) return view(eye);
        const double separation = eyeSeparation > 0.0 ? eyeSeparation : eye.distance / 30.0;
        return sideBySide(view(eye.shiftedSideways(-separation / 2)), view(eye.shiftedSideways(separation / 2)));
      };
      if (turntable == 0) {
        writePng(frame(camera), renderOut);
      } else {
        const openvdb::Vec3d centre = raycaster.worldBounds().getCenter(), vertical = camera.vertical();
        const Progress bar = progressBar("turntable", false);  // also ends the turn at Ctrl+C
        writeFrameSequence(renderOut, turntable, [&](int k) {
          const Camera turned = camera.turnedAbout(centre, vertical, 360.0 * k / turntable);
          if (settings.lens && lensAuto) {
            // Each view has its own occluders in front of what the lens looks for; a view whose
            // ray meets nothing keeps the lens of the view before.
            RenderSettings plain = settings;
            plain.lens.reset();
            try {
              settings.lens = autoLens(raycaster, turned, plain, lensBase.center, lensBase);
              if (animFrame >= 0.0) settings.lens = lensAnimationFrame(*settings.lens, animFrame, animDuration);
            } catch (const Error&) {
            }
          }
          return frame(turned);
        }, [&](int written, int count) {
          bar(double(written) / double(count));
        });
        std::cout << renderOut.string() << ": " << turntable << " frames of a full turn\n";
      }
    } else if (*sliceCmd) {
      refuseOverwritingInput(sliceOut, {sliceIn});
      const Volume volume = readVolume(sliceIn);
      // Each of --window and --level given replaces its half of the scan's default.
      const WindowLevel given = windowLevel;
      windowLevel = defaultWindowLevel(volume.info);
      if (windowOption->count()) windowLevel.window = given.window;
      if (levelOption->count()) windowLevel.level = given.level;
      Image image;
      if (!point.empty() || !normal.empty()) {
        if (point.size() != 3 || normal.size() != 3) throw Error("an oblique slice needs both --point and --normal");
        image = obliqueSlice(volume, openvdb::Vec3d(point[0], point[1], point[2]),
                             openvdb::Vec3d(normal[0], normal[1], normal[2]), windowLevel);
      } else {
        const SliceAxis axis = parseSliceAxis(axisName);
        const int a = axis == SliceAxis::Axial ? 2 : axis == SliceAxis::Coronal ? 1 : 0;
        image = axisSlice(volume, axis, sliceIndex >= 0 ? sliceIndex : volume.info.dims[a] / 2, windowLevel);
      }
      writePng(image, sliceOut);
    } else if (*selectCmd) {
      RenderSettings settings = selectView.settings();
      std::vector<fs::path> selectInputs = selectView.inputs();
      selectInputs.push_back(selectIn);
      refuseOverwritingInput(selectOut, selectInputs);
      if (separate < 0) throw Error("--separate must be 0 or more");
      Volume volume = readVolume(selectIn);
      Raycaster raycaster(volume);
      raycaster.setTransferFunction(selectView.transferFunction(volume));
      const Camera camera = selectView.makeCamera(raycaster, volume.info);
      const openvdb::MaskGrid::Ptr kept = selectView.kept(), hidden = selectView.hidden();
      settings.view = kept ? VoxelView{kept.get(), true} : VoxelView{hidden.get(), false};
      GrowOptions options = GrowOptions::forValueRange(volume.info.valueMin, volume.info.valueMax);
      if (maxGradient) options.maxGradient = *maxGradient;
      if (tolerance) options.valueTolerance = *tolerance;
      options.erosionSteps = separate;
      const PickedObject picked = selectObject(raycaster, camera, settings, pixel[0], pixel[1], options);
      volume.info.source = selectIn.string();
      writeSelection(volume, picked.mask, selectOut);
      printSelection(picked.hit.voxel, picked.hit.value, picked.hit.depth, picked.facts, volume.info.units, selectJson, std::cout);
    } else if (*meshCmd) {
      refuseOverwritingInput(meshOut, {meshIn, meshMask});
      const Volume volume = readVolume(meshIn);
      IsosurfaceOptions options;
      openvdb::MaskGrid::Ptr mask;
      if (!meshMask.empty()) {
        mask = readMask(meshMask);
        options.mask = mask.get();
      }
      if (!meshRegion.empty())
        options.region = openvdb::CoordBBox(openvdb::Coord(meshRegion[0], meshRegion[1], meshRegion[2]),
                                            openvdb::Coord(meshRegion[3], meshRegion[4], meshRegion[5]));
      const openvdb::Coord dims = volume.info.dims;
      if (!meshClose && dims.x() > 0 && dims.y() > 0 && dims.z() > 0)
        options.domain = openvdb::CoordBBox(openvdb::Coord(0), dims.offsetBy(-1));
      options.progress = progressBar("meshing", false);
      const Mesh mesh = extractIsosurface(*volume.grid, meshIso, options);
      if (mesh.triangles.empty()) throw Error(noSurfaceMessage(volume, meshIso));
      writeMesh(mesh, meshOut);
      const MeshFacts facts = meshFacts(mesh);
      std::cout << std::setprecision(6) << "wrote " << meshOut.string() << "\n"
                << "points     " << withThousands(facts.points) << "\n"
                << "triangles  " << withThousands(facts.triangles) << "\n"
                << "area       " << facts.area << " mm^2\n";
      if (facts.closed) std::cout << "volume     " << facts.volume << " mm^3 (" << facts.volume / 1000.0 << " ml), closed\n";
      else std::cout << "volume     open surface (" << withThousands(facts.openEdges) << " open edges)\n";
      std::cout << "bounds     " << facts.bounds.min() << " .. " << facts.bounds.max() << " mm\n";
    } else if (*synthCmd) {
      const Volume volume = synthVolume(synthKind, synthSize, progressBar("density", false));
      writeVolume(volume, synthOut);
      std::cout << "wrote " << synthOut.string() << "\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "voxlens: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
