// Kernel density estimation at the thesis' scales: the flow case (4595 streamlines, ~183K
// points, into 500^3) and the DTI case (120593 fibres, 6.4M points, into 512^3 with r = 15),
// beside the brute-force per-point splat (every sample splats the whole 3D kernel) timed on a
// subset of the same set and extrapolated by sample count.
//
// Usage: voxlens_bench_kde [runs]. Each case runs in its own process (this binary re-executed
// with --case), so that its peak RSS is its own; times are taken in-process (TBB does not work
// in forked children).
#include <voxlens/ingest/Density.h>
#include <voxlens/ingest/Synth.h>

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <spawn.h>
#include <string>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

extern char** environ;

namespace voxlens {
namespace {

struct Case {
  const char* name;
  int resolution;
  double radius;
  double targetSeconds;
};
const Case kCases[] = {{"flow", 500, 8.0, 3.0}, {"dti", 512, 15.0, 30.0}};

PolylineSet caseSet(const std::string& name) { return name == "flow" ? synthFlowLines(4595) : synthFibreTracts(120593, 53); }

double secondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::size_t samplesOf(const PolylineSet& set, const KdeFrame& frame, std::size_t lines) {
  std::size_t n = 0;
  forEachSample(set, frame, true, 0, lines, [&](const openvdb::Vec3d&, double) { ++n; });
  return n;
}

/// One case in this process: prints "points samples activeVoxels peakRssKiB peerSamples peerSeconds seconds...";
/// the peak RSS is read before the peer runs (its dense array is not voxlens' memory).
int runCase(const Case& c, int runs) {
  const PolylineSet set = caseSet(c.name);
  KdeOptions options;
  options.resolution = c.resolution;
  options.radius = c.radius;
  const KdeFrame frame = kdeFrame(set, options);
  std::vector<double> seconds;
  std::uint64_t active = 0;
  for (int r = 0; r < runs; ++r) {
    const auto start = std::chrono::steady_clock::now();
    const Volume volume = densityVolume(set, options);
    seconds.push_back(secondsSince(start));
    active = volume.grid->activeVoxelCount();
  }
  rusage usage{};
  ::getrusage(RUSAGE_SELF, &usage);
  // The peer on the first lines of the set, about two seconds' worth.
  const std::size_t kernelVoxels = std::size_t(std::pow(2 * std::ceil(c.radius) + 1, 3));
  const std::size_t budget = std::max<std::size_t>(50, std::size_t(2e9 / (8.0 * double(kernelVoxels) * 4.0)));
  std::size_t lines = 1;
  while (lines < set.count() && samplesOf(set, frame, lines) < budget) lines = std::min(set.count(), lines * 2);
  const std::size_t peerSamples = samplesOf(set, frame, lines);
  const auto start = std::chrono::steady_clock::now();
  (void)splatDensityReference(set, options, 0, lines);
  const double peerSeconds = secondsSince(start);
  std::printf("%zu %zu %llu %ld %zu %.6f", set.points.size(), samplesOf(set, frame, set.count()), (unsigned long long)active,
              usage.ru_maxrss, peerSamples, peerSeconds);
  for (double s : seconds) std::printf(" %.6f", s);
  std::printf("\n");
  return 0;
}

struct Result {
  std::size_t points = 0, samples = 0, peerSamples = 0;
  unsigned long long active = 0;
  double peerSeconds = 0.0, peakRssMiB = 0.0;
  std::vector<double> seconds;
};

/// Runs a case in a fresh process of this binary and reads its line.
bool runChild(const char* self, const Case& c, int runs, Result& result) {
  int channel[2];
  if (::pipe(channel) != 0) return false;
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, channel[1], STDOUT_FILENO);
  posix_spawn_file_actions_addclose(&actions, channel[0]);
  const std::string runsText = std::to_string(runs);
  char* argv[] = {const_cast<char*>(self), const_cast<char*>("--case"), const_cast<char*>(c.name),
                  const_cast<char*>(runsText.c_str()), nullptr};
  pid_t child = 0;
  const int spawned = posix_spawn(&child, "/proc/self/exe", &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(channel[1]);
  if (spawned != 0) return false;
  std::string text;
  char buffer[4096];
  for (ssize_t n; (n = ::read(channel[0], buffer, sizeof buffer)) > 0;) text.append(buffer, size_t(n));
  ::close(channel[0]);
  int status = 0;
  ::waitpid(child, &status, 0);
  char* p = text.data();
  result.points = std::strtoull(p, &p, 10);
  result.samples = std::strtoull(p, &p, 10);
  result.active = std::strtoull(p, &p, 10);
  result.peakRssMiB = double(std::strtoull(p, &p, 10)) / 1024.0;
  result.peerSamples = std::strtoull(p, &p, 10);
  result.peerSeconds = std::strtod(p, &p);
  for (char* end = p;; p = end) {
    const double s = std::strtod(p, &end);
    if (end == p) break;
    result.seconds.push_back(s);
  }
  return WIFEXITED(status) && WEXITSTATUS(status) == 0 && !result.seconds.empty();
}

}  // namespace
}  // namespace voxlens

int main(int argc, char** argv) {
  using namespace voxlens;
  if (argc >= 4 && std::strcmp(argv[1], "--case") == 0)
    for (const Case& c : kCases)
      if (c.name == std::string(argv[2])) return runCase(c, std::max(1, std::atoi(argv[3])));
  const int runs = argc > 1 ? std::max(1, std::atoi(argv[1])) : 3;
  std::printf("KDE of polylines, Gaussian kernel weighted by length, %d runs per case, %ld cores\n\n", runs,
              ::sysconf(_SC_NPROCESSORS_ONLN));
  std::printf("| case | points | samples | grid | radius | active voxels | voxlens s (min / median) | peak RSS | "
              "brute-force splat s (extrapolated from its subset) | ratio (peer / voxlens median) | target |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  int failures = 0;
  for (const Case& c : kCases) {
    Result r;
    if (!runChild(argv[0], c, runs, r)) {
      std::printf("| %s | failed to run |\n", c.name);
      ++failures;
      continue;
    }
    std::sort(r.seconds.begin(), r.seconds.end());
    const double median = r.seconds[r.seconds.size() / 2];
    const double peer = r.peerSeconds * double(r.samples) / double(r.peerSamples);
    std::printf("| %s | %zu | %zu | %d^3 | %.0f | %llu | %.2f / %.2f | %.0f MiB | %.0f (%.2f s for %zu samples) | %.0fx | "
                "under %.0f s: %s |\n",
                c.name, r.points, r.samples, c.resolution, c.radius, r.active, r.seconds.front(), median, r.peakRssMiB, peer,
                r.peerSeconds, r.peerSamples, peer / median, c.targetSeconds, median < c.targetSeconds ? "met" : "missed");
  }
  return failures;
}
