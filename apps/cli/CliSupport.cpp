// What every subcommand shares: outputs never written over inputs, Ctrl+C, progress bars,
// numbers as people read them, and the facts of a volume or of this machine.
#include "Command.h"

#include <voxlens/render/Simd.h>

#include <openvdb/tools/Count.h>

#include <cstdio>
#include <iomanip>
#include <sstream>
#include <unistd.h>

namespace voxlens::cli {

namespace fs = std::filesystem;

void refuseBadOutput(const fs::path& output, const std::vector<fs::path>& inputs) {
  std::error_code ec;
  for (const auto& input : inputs)
    if (fs::exists(output, ec) && fs::equivalent(output, input, ec))
      throw errorAbout(output.string(), "is an input file; voxlens never writes over its input");
  const fs::path folder = output.has_parent_path() ? output.parent_path() : fs::path(".");
  if (!fs::is_directory(folder, ec)) throw errorAbout(output.string(), "its folder " + folder.string() + " does not exist");
}


std::pair<int, int> parseImageSize(const std::string& size) {
  int width = 0, height = 0;
  char x = 0;
  std::istringstream in(size);
  if (!(in >> width >> x >> height) || x != 'x' || !in.eof()) throw Error("--size " + size + ": expected WIDTHxHEIGHT, e.g. 1280x720");
  return {width, height};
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

}  // namespace voxlens::cli
