// bench/ingest: a 512^3 u16 raw scan (the synthetic bag, HU + 1024) to a sparse grid and to a
// Blosc .vdb, beside the time to merely read the file and copy it into a dense array.
// Usage: voxlens_bench_ingest [size=512] [runs=5] [workdir=/tmp]
#include "BenchUtil.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Synth.h>

#include <cstring>
#include <filesystem>
#include <fstream>

using namespace voxlens;
namespace fs = std::filesystem;

int main(int argc, char** argv) {
  const int size = argc > 1 ? std::atoi(argv[1]) : 512;
  const int runs = argc > 2 ? std::atoi(argv[2]) : 5;
  const fs::path dir = argc > 3 ? fs::path(argv[3]) : fs::temp_directory_path();
  const fs::path raw = dir / ("voxlens-bench-bag" + std::to_string(size) + ".u16");
  const fs::path vdb = dir / ("voxlens-bench-bag" + std::to_string(size) + ".vdb");
  const openvdb::Coord dims(size);
  const size_t voxels = size_t(size) * size * size, bytes = voxels * 2;

  if (!fs::exists(raw) || fs::file_size(raw) != bytes) {
    // Made in a child so that this process stays small: children inherit its resident pages.
    std::printf("making %s from the synthetic bag ...\n", raw.c_str());
    bench::measure("make", 1, [&] {
    const Volume bag = synthBaggage(size);
    const auto values = toDense(*bag.grid, dims);
    std::vector<std::uint16_t> u16(voxels);
    for (size_t n = 0; n < voxels; ++n) u16[n] = std::uint16_t(std::clamp(values[n] + 1024.0f, 0.0f, 65535.0f));
    std::ofstream(raw, std::ios::binary).write(reinterpret_cast<const char*>(u16.data()), std::streamsize(bytes));
    });
  }

  RawLayout layout;
  layout.dims = dims;
  layout.type = ScalarType::U16;
  const float threshold = 124.0f;  // -900 HU + 1024

  std::vector<bench::Measurement> results;
  results.push_back(bench::measure("read file + copy to dense array (peer)", runs, [&] {
    std::vector<std::uint16_t> file(voxels), dense(voxels);
    std::ifstream(raw, std::ios::binary).read(reinterpret_cast<char*>(file.data()), std::streamsize(bytes));
    std::memcpy(dense.data(), file.data(), bytes);
    if (dense[voxels / 2] == 12345) std::puts("");  // keep the copy
  }));
  results.push_back(bench::measure("voxlens ingest to sparse grid", runs, [&] {
    const Volume v = ingest(readRaw(raw, layout), threshold);
    if (v.grid->activeVoxelCount() == 0) std::puts("empty");
  }));
  results.push_back(bench::measure("voxlens ingest to Blosc .vdb file", runs, [&] {
    writeVolume(ingest(readRaw(raw, layout), threshold), vdb);
  }));

  const Volume v = readVolume(vdb);
  std::printf("\n%d^3 u16 raw (%.0f MiB), %.1f%% active, %zu leaves, .vdb %.0f MiB, 2 threads\n", size,
              double(bytes) / (1 << 20), 100.0 * double(v.grid->activeVoxelCount()) / double(voxels),
              size_t(v.grid->tree().leafCount()), double(fs::file_size(vdb)) / (1 << 20));
  std::printf("%-40s %9s %9s %9s %12s %10s\n", "job", "min s", "median s", "MB/s", "peak RSS MiB", "x peer");
  for (const auto& r : results)
    std::printf("%-40s %9.3f %9.3f %9.0f %12.0f %10.2f\n", r.name.c_str(), r.min(), r.median(),
                double(bytes) / 1e6 / r.median(), r.peakRssMiB, r.median() / results[0].median());
  std::printf("targets: ingest within 3x of read+copy; peak RSS under 2x the dense size (%.0f MiB)\n",
              2.0 * double(bytes) / (1 << 20));
  fs::remove(vdb);
  return 0;
}
