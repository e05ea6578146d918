// voxlens ingest: a scan (raw, MetaImage, NRRD, VTK, NIfTI, DICOM) to a sparse .vdb, or polylines to their density.
#include "Command.h"

#include <CLI/CLI.hpp>
#include <voxlens/distributed/Distributed.h>
#include <voxlens/ingest/Density.h>
#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Polylines.h>
#include <voxlens/sparse/Warnings.h>

#include <cmath>
#include <iostream>

namespace voxlens::cli {

namespace fs = std::filesystem;

namespace {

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

/// The options and the job of `voxlens ingest`.
class IngestCommand final : public Command {
 public:
  IngestCommand(CLI::App& cli, const Ranks* ranks) : ranks_(ranks) {
    ingestCmd = cli.add_subcommand("ingest", "Turn a scan (raw, MHD, NRRD, VTK, DICOM) into a sparse .vdb");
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
    ingestCmd->add_option("--frame", frame, "NIfTI: the volume of a 4D file (0: the first)")->capture_default_str();
    ingestCmd->add_flag("-q,--quiet", quiet, "no progress bar, no warnings, no facts printed");
    polylines.addTo(ingestCmd);
    app = ingestCmd;
  }

  int run() override {
    const bool plot3d = PolylineIngestOptions::isPlot3d(inputs);
    if (plot3d || polylines.appliesTo(inputs)) {
      if (inputs.size() != 1 && !plot3d)
        throw Error("ingest --kde reads one polyline file (or a PLOT3D grid and its Q file), " + std::to_string(inputs.size()) + " were given");
      refuseBadOutput(output, inputs);
      // On MPI's ranks every rank reads the polylines, and rank 0 alone reports.
      const bool reports = !quiet && (!ranks_ || ranks_->rank() == 0);
      PolylineSet set;
      const auto read = [&] {
        PolylineReadOptions readOptions = polylines.readOptions();
        readOptions.seeding.progress = progressBar("tracing", !reports);
        set = plot3d ? withoutOutlierPoints(readPlot3dFlow(inputs[0], inputs[1], readOptions.seeding))
                     : readPolylines(inputs[0], readOptions);
      };
      if (ranks_) ranks_->together(read);
      else read();
      const std::optional<Volume> volume =
          ranks_ ? densityOnRanks(*ranks_, set, polylines.filter(), polylines.kdeOptions())
                 : densityVolume(set, polylines.filter(), polylines.kdeOptions(), progressBar("density", quiet));
      if (!volume) return 0;  // another rank than 0
      writeVolume(*volume, output);
      if (reports) printInfo(output, std::cout);
    } else {
      if (ranks_) throw Error("ingest of a scan runs in one process: under mpirun, only ingest --kde (polylines) is distributed");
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
      refuseBadOutput(output, inputs);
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
    }
    return 0;
  }

 private:
  const Ranks* ranks_;
  CLI::App* ingestCmd = nullptr;
  std::vector<fs::path> inputs;
  fs::path output;
  std::vector<int> dims;
  std::string typeName = "u8", endianName = "little";
  std::uint64_t headerBytes = 0;
  std::vector<double> spacing{1.0, 1.0, 1.0};
  std::optional<float> threshold;
  DicomOptions dicom;
  bool quiet = false;
  int frame = 0;
  PolylineIngestOptions polylines;
};

}  // namespace

std::unique_ptr<Command> ingestCommand(CLI::App& cli, const Ranks* ranks) { return std::make_unique<IngestCommand>(cli, ranks); }

}  // namespace voxlens::cli
