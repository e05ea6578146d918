// voxlens_bench_distributed: one frame of a .vdb rendered sort-last on MPI ranks, one thread per
// rank: each rank's render time (its raycaster made and its brick rendered), IceT's compositing
// time, the samples its rays took and its peak RSS; then the load balance and compositing's
// share of the frame. Without mpirun (or with one rank) the same frame in one process: the
// work and memory the ranks' shares are compared with.
//   voxlens_bench_distributed BAG.vdb [RUNS]            one process
//   mpirun -np N voxlens_bench_distributed BAG.vdb [RUNS]
// On a machine with fewer cores than ranks, ranks share cores: compare work and memory per
// rank, not wall-clock speed-up. tools/bench-distributed.sh runs N = 1, 2 and 4.
#include <voxlens/distributed/Distributed.h>
#include <voxlens/render/TransferFunction.h>

#include <mpi.h>
#include <sys/resource.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <string>
#include <vector>

using namespace voxlens;

namespace {

struct Runs {
  std::vector<double> render, cpu, composite;
  std::uint64_t samples = 0;
  static double min(std::vector<double> v) { return *std::min_element(v.begin(), v.end()); }
  static double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  }
};

double peakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;  // kilobytes on Linux
}

RenderJob benchJob(const openvdb::BBoxd& bounds) {
  RenderJob job;
  job.settings.width = 1280;
  job.settings.height = 720;
  job.settings.step = 1.0;
  job.camera = Camera::fitted(bounds, 30, 20);
  return job;
}

}  // namespace

int main(int argc, char** argv) {
  const auto ranks = Ranks::joinIfLaunched(argc, argv);
  if (argc < 2) {
    std::fprintf(stderr, "usage: [mpirun -np N] %s BAG.vdb [RUNS]\n", argv[0]);
    return 2;
  }
  const int runs = argc > 2 ? std::max(1, std::atoi(argv[2])) : 3;
  const tbb::global_control oneThread(tbb::global_control::max_allowed_parallelism, 1);
  Runs mine;
  try {
    if (!ranks) {
      const Volume volume = readVolume(argv[1]);
      const TransferFunction tf = namedTransferFunction("baggage", std::nullopt, volume.info);
      for (int r = 0; r < runs; ++r) {
        const auto start = std::chrono::steady_clock::now();
        const std::clock_t cpu = std::clock();
        Raycaster raycaster(volume);
        raycaster.setTransferFunction(tf);
        const RenderJob job = benchJob(raycaster.worldBounds());
        RenderStats stats;
        Image frame;
        renderFrame(raycaster, job.camera, job.settings, FrameLayout{}, frame, nullptr, &stats);
        mine.render.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
        mine.cpu.push_back(double(std::clock() - cpu) * 1e3 / CLOCKS_PER_SEC);
        mine.composite.push_back(0.0);
        mine.samples = stats.samples;
      }
      std::printf("| ranks | rank | render ms min | median | render CPU ms median | composite ms median | samples | peak RSS MiB |\n"
                  "|---|---|---|---|---|---|---|---|\n");
      std::printf("| 1 (one process) | 0 | %.0f | %.0f | %.0f | - | %llu | %.0f |\n", Runs::min(mine.render), Runs::median(mine.render),
                  Runs::median(mine.cpu), static_cast<unsigned long long>(mine.samples), peakRssMiB());
      return 0;
    }
    const RankBrick brick = readRankBrick(*ranks, argv[1]);
    const TransferFunction tf = namedTransferFunction("baggage", std::nullopt, brick.volume.info);
    for (int r = 0; r < runs; ++r) {
      RankTimes times;
      renderOnRanks(*ranks, brick, tf, benchJob(brick.worldBounds), &times);
      mine.render.push_back(times.renderMs);
      mine.cpu.push_back(times.renderCpuMs);
      mine.composite.push_back(times.compositeMs);
      mine.samples = times.samples;
    }
  } catch (const std::exception& e) {
    if (!ranks || ranks->rank() == 0) std::fprintf(stderr, "voxlens_bench_distributed: %s\n", e.what());
    return 1;
  }
  // Rank 0 gathers every rank's row.
  constexpr int kColumns = 6;
  const double row[kColumns] = {Runs::min(mine.render), Runs::median(mine.render), Runs::median(mine.cpu),
                                Runs::median(mine.composite), double(mine.samples), peakRssMiB()};
  std::vector<double> rows(size_t(ranks->size()) * kColumns);
  MPI_Gather(row, kColumns, MPI_DOUBLE, rows.data(), kColumns, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  if (ranks->rank() != 0) return 0;
  double slowest = 0.0, sum = 0.0, mostCpu = 0.0, sumCpu = 0.0, samples = 0.0, composite = 0.0;
  for (int r = 0; r < ranks->size(); ++r) {
    const double* v = &rows[size_t(r) * kColumns];
    std::printf("| %d | %d | %.0f | %.0f | %.0f | %.1f | %.0f | %.0f |\n", ranks->size(), r, v[0], v[1], v[2], v[3], v[4], v[5]);
    slowest = std::max(slowest, v[1]);
    sum += v[1];
    mostCpu = std::max(mostCpu, v[2]);
    sumCpu += v[2];
    composite = std::max(composite, v[3]);
    samples += v[4];
  }
  const double n = ranks->size();
  std::printf("ranks %d: slowest / mean render time %.2f, CPU time %.2f; compositing %.1f%% of the frame (slowest render + "
              "compositing); samples, all ranks: %.0f\n",
              ranks->size(), slowest / (sum / n), mostCpu / (sumCpu / n), 100.0 * composite / (slowest + composite), samples);
  return 0;
}
