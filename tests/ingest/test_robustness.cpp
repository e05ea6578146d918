// Robustness: real files truncated and bit-flipped must be read or refused with voxlens::Error,
// never crash, hang or throw anything else. Run under ASan+UBSan in CI (label "robustness").
#include "TestUtil.h"
#include "TrxWriter.h"

#include <voxlens/ingest/Density.h>
#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Polylines.h>

#include <tbb/global_control.h>

#include <random>

namespace voxlens {
namespace {

// The DICOM and .vdb readers parse first in a forked child (sparse/Sandbox.h). Under the GCC 12
// AddressSanitizer, a fork while a TBB worker holds ASan's allocator lock leaves the child waiting
// on that lock forever (glibc's own malloc resets its locks at fork; ASan's does not): seen as a
// hung DamagedDicom. One thread here: no worker exists when the tests fork.
const tbb::global_control oneThread(tbb::global_control::max_allowed_parallelism, 1);

using test::TempDir;
namespace fs = std::filesystem;

/// Damaged copies of a file: cut at several lengths, and with bits flipped (fixed seed).
std::vector<std::vector<char>> damagedCopies(const std::vector<char>& original, int flips) {
  std::vector<std::vector<char>> copies;
  for (double fraction : {0.0, 0.01, 0.1, 0.5, 0.9, 0.999})
    copies.emplace_back(original.begin(), original.begin() + std::ptrdiff_t(double(original.size()) * fraction));
  std::mt19937 random(1234);
  for (int n = 0; n < flips; ++n) {
    auto copy = original;
    // Flip bits in the first kilobytes (headers) more often than in the payload.
    const size_t limit = (n % 2 == 0) ? std::min<size_t>(copy.size(), 2048) : copy.size();
    for (int bit = 0; bit < 1 + n % 4; ++bit) {
      const size_t at = random() % limit;
      copy[at] = char(copy[at] ^ char(1 << (random() % 8)));
    }
    copies.push_back(std::move(copy));
  }
  return copies;
}

/// Reads every damaged copy of source (saved under the same name) with read.
void expectReadOrCleanError(const fs::path& source, const std::function<void(const fs::path&)>& read,
                            int flips = 24, const std::vector<fs::path>& companions = {}) {
  TempDir dir;
  for (const auto& companion : companions) fs::copy_file(companion, dir / companion.filename().string());
  const auto original = test::readBytes(source);
  const auto target = dir / source.filename().string();
  int refused = 0, read_ok = 0;
  for (const auto& copy : damagedCopies(original, flips)) {
    test::writeBytes(target, copy.data(), copy.size());
    try {
      read(target);
      ++read_ok;
    } catch (const Error& e) {
      ++refused;
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << source << ": a damaged copy threw a non-voxlens exception: " << e.what();
    }
  }
  EXPECT_GT(refused, 0) << source << ": no damaged copy was refused";
}

auto ingestScan = [](const fs::path& path) { ingest(readScan({path}, {})); };

TEST(Robustness, DamagedMetaImageAndNrrd) {
  const auto mhd = test::sharedData("volumes/HeadMRVolume.mhd");
  expectReadOrCleanError(mhd, ingestScan, 24, {test::sharedData("volumes/HeadMRVolume.raw")});
  expectReadOrCleanError(test::sharedData("volumes/HeadMRVolume.raw"),
                         [&](const fs::path& raw) {
                           fs::copy_file(mhd, raw.parent_path() / "HeadMRVolume.mhd", fs::copy_options::overwrite_existing);
                           ingestScan(raw.parent_path() / "HeadMRVolume.mhd");
                         }, 4);
  expectReadOrCleanError(test::sharedData("volumes/frogtissue.zraw"),
                         [&](const fs::path& raw) {
                           fs::copy_file(test::sharedData("volumes/frogtissue.mhd"), raw.parent_path() / "frogtissue.mhd",
                                         fs::copy_options::overwrite_existing);
                           ingestScan(raw.parent_path() / "frogtissue.mhd");
                         }, 8);
  expectReadOrCleanError(test::sharedData("volumes/FLAIR.nrrd"), ingestScan, 16);
  expectReadOrCleanError(test::sharedData("volumes/ironProt.vtk"), ingestScan, 16);  // VTK legacy binary
}

/// Reads polylines and estimates their density at a small resolution: damaged coordinates
/// must not break the KDE either.
auto ingestPolylines = [](const fs::path& path) {
  KdeOptions options;
  options.resolution = 48;
  options.radius = 2.0;
  densityVolume(readPolylines(path), options);
};

TEST(Robustness, DamagedNifti) {
  expectReadOrCleanError(test::sharedData("volumes/nifti/anatomical.nii"), ingestScan, 24);         // big-endian NIfTI-1
  expectReadOrCleanError(test::sharedData("volumes/nifti/example_nifti2.nii.gz"), ingestScan, 24);  // gzipped NIfTI-2
}

TEST(Robustness, DamagedTractsAndTrajectories) {
  expectReadOrCleanError(test::sharedData("streamlines/tract.IFOF_R.trk"), ingestPolylines, 24);
  expectReadOrCleanError(test::sharedData("streamlines/tract.SLF1_R.tck"), ingestPolylines, 24);
  {  // the same tract as TRX (a zip): damaged headers, CRCs and sizes
    TempDir dir;
    const PolylineSet tck = readTck(test::sharedData("streamlines/tract.SLF1_R.tck"));
    std::vector<float> positions;
    for (const auto& p : tck.points) positions.insert(positions.end(), {p.x(), p.y(), p.z()});
    test::writeZip(dir / "tract.trx", {{"header.json", test::trxHeader(tck.points.size(), tck.count())},
                                       {"positions.3.float32", test::bytesOf(positions)},
                                       {"offsets.uint64", test::bytesOf(std::vector<std::uint64_t>(tck.starts.begin(), tck.starts.end() - 1))}});
    expectReadOrCleanError(dir / "tract.trx", ingestPolylines, 24);
  }
  expectReadOrCleanError(test::sharedData("streamlines/tract.FAT_R.vtk"), ingestPolylines, 16);
  expectReadOrCleanError(test::sharedData("trajectories/ajaccio.json.gz"), ingestPolylines, 16);
  expectReadOrCleanError(test::sharedData("trajectories/trace_full_ac671b.json"), ingestPolylines, 16);
}

TEST(Robustness, DamagedDicom) {
  expectReadOrCleanError(test::sharedData("dicom/single_pydicom/CT_small.dcm"), ingestScan, 16);
  expectReadOrCleanError(test::sharedData("dicom/single_pydicom/MR_small_RLE.dcm"), ingestScan, 8);
  expectReadOrCleanError(test::sharedData("dicom/single_pydicom/MR_small_jpeg_ls_lossless.dcm"), ingestScan, 8);
  expectReadOrCleanError(test::sharedData("dicom/single_pydicom/MR_small_jp2klossless.dcm"), ingestScan, 8);
}

TEST(Robustness, DamagedVdb) {
  TempDir dir;
  const auto path = dir / "head.vdb";
  writeVolume(ingest(readScan({test::sharedData("volumes/HeadMRVolume.mhd")}, {})), path);
  expectReadOrCleanError(path, [](const fs::path& p) { readVolume(p); }, 12);
}

}  // namespace
}  // namespace voxlens
