// voxlens render on MPI ranks (mpirun -np N, loopback): each rank renders its brick and IceT
// composites, against the same command in one process.
#include "TestUtil.h"

#include <voxlens/render/Camera.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/sparse/Bricks.h>
#include <voxlens/sparse/Volume.h>

#include <png.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cstdlib>

using namespace voxlens;
using namespace voxlens::test;

namespace {

/// An 8-bit RGB PNG's bytes (libpng's simplified reader).
std::vector<unsigned char> pngPixels(const fs::path& path, int* width = nullptr) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, path.c_str())) return {};
  image.format = PNG_FORMAT_RGB;
  std::vector<unsigned char> pixels(PNG_IMAGE_SIZE(image));
  png_image_finish_read(&image, nullptr, pixels.data(), 0, nullptr);
  if (width) *width = int(image.width);
  return pixels;
}

/// mpirun over `ranks` processes of the command line (one program), or of several (MPMD, "a : b").
int mpirun(int ranks, const std::string& args, std::string* err = nullptr) {
  const std::string root = geteuid() == 0 ? " --allow-run-as-root" : "";
  // A rank that hangs fails the test instead of holding it. Shared-memory messages are copied
  // through a buffer: containers that forbid ptrace make Open MPI's cross-memory copies fail.
  return runCommand("timeout 240 " + std::string(VOXLENS_MPIEXEC) + root +
                        " --oversubscribe --mca btl_vader_single_copy_mechanism none -np " + std::to_string(ranks) + " " + args,
                    nullptr, err);
}

class Mpi : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    // Whether this machine can start MPI processes at all (a container may forbid it): if not,
    // every test says so and skips, with mpirun's own words.
    mpirunFails_ = new std::string;
    if (mpirun(2, "true", mpirunFails_) == 0) mpirunFails_->clear();
    else if (mpirunFails_->empty()) *mpirunFails_ = "mpirun -np 2 true failed";
    ASSERT_EQ(runVoxlens("synth baggage --size 128 -o " + bag().string()), 0);
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete mpirunFails_;
  }
  void SetUp() override {
    if (!mpirunFails_->empty()) GTEST_SKIP() << "this machine cannot start MPI processes: " << *mpirunFails_;
  }
  static fs::path bag() { return *dir_ / "bag.vdb"; }
  static fs::path dir() { return dir_->path(); }
  static TempDir* dir_;
  static std::string* mpirunFails_;
};
TempDir* Mpi::dir_ = nullptr;
std::string* Mpi::mpirunFails_ = nullptr;

/// The lines voxlens printed (mpirun adds its own about the exit status).
int voxlensLines(const std::string& err) {
  int lines = 0;
  for (size_t at = 0; (at = err.find("voxlens: ", at)) != std::string::npos; ++at) lines += at == 0 || err[at - 1] == '\n';
  return lines;
}

/// The largest difference of any channel between two PNGs of one size.
int largestDifference(const std::vector<unsigned char>& a, const std::vector<unsigned char>& b) {
  EXPECT_EQ(a.size(), b.size());
  int worst = a.size() == b.size() ? 0 : 255;
  for (size_t n = 0; n < std::min(a.size(), b.size()); ++n) worst = std::max(worst, std::abs(int(a[n]) - int(b[n])));
  return worst;
}

}  // namespace

TEST_F(Mpi, RanksRenderTheFrameOfOneProcess) {
  // Views from around the bag (the bricks' order flips between them), a stereo pair (each eye
  // in its own order), a view with an object hidden, and the isosurface inside the volume and
  // alone (each rank meshes the cells its brick owns).
  const fs::path hidden = dir() / "mug.vdb";
  ASSERT_EQ(runVoxlens("select " + bag().string() + " --size 161x121 --pixel 80 78 -o " + hidden.string()), 0);
  const std::vector<std::string> views = {"--azimuth 30 --elevation 20", "--azimuth 210 --elevation -40",
                                          "--azimuth 100 --stereo", "--hide " + hidden.string(), "--surface 400 --azimuth 60",
                                          "--surface 400 --surface-only --azimuth 60", "--surface 400 --stereo --azimuth 200"};
  for (size_t v = 0; v < views.size(); ++v) {
    const std::string args = "render " + bag().string() + " --size 161x121 --step 1 " + views[v] + " -o ";
    const fs::path single = dir() / ("single-" + std::to_string(v) + ".png");
    ASSERT_EQ(runVoxlens(args + single.string()), 0);
    const auto plain = pngPixels(single);
    ASSERT_FALSE(plain.empty());
    for (int ranks = 1; ranks <= 4; ++ranks) {
      const fs::path out = dir() / ("ranks-" + std::to_string(ranks) + "-" + std::to_string(v) + ".png");
      std::string err;
      ASSERT_EQ(mpirun(ranks, std::string(VOXLENS_BIN) + " " + args + out.string(), &err), 0) << err;
      // The same frame: each brick's rays end where the one-process ray ends, so only the
      // rounding of a sum taken in another order may move a channel by one level.
      EXPECT_LE(largestDifference(pngPixels(out), plain), 1) << ranks << " ranks, " << views[v];
    }
  }
}

TEST_F(Mpi, ViewsDownASplitPlaneAreTheFrameOfOneProcess) {
  // An eye on the root plane of the split the ranks make, looking along it (odd frame sides put
  // a column or row of rays in the plane), in perspective and orthographic.
  const Volume lazy = readVolumeLazily(bag());
  for (int ranks = 2; ranks <= 4; ++ranks)
    for (const bool orthographic : {false, true}) {
      const BrickSplit split = splitIntoBricks(activeBlockCounts(*lazy.grid), lazy.info.dims, ranks);
      const int axis = split.nodes[0].axis;
      Camera camera = Camera::fitted(worldBoxOf(*lazy.grid, lazy.grid->evalActiveVoxelBoundingBox()), 0, 0);
      openvdb::Vec3d target = lazy.grid->worldToIndex(camera.target);
      target[axis] = split.nodes[0].plane;
      camera.target = lazy.grid->indexToWorld(target);
      if (axis == 2) camera.orientation = openvdb::math::Quatd(openvdb::Vec3d(1, 0, 0), M_PI / 2);
      camera.orthographic = orthographic;
      camera.orthoHeight = 400.0;
      const fs::path json = dir() / "plane.json";
      camera.save(json);
      const std::string args = "render " + bag().string() + " --size 161x121 --step 1 --camera " + json.string() + " -o ";
      const fs::path single = dir() / "plane-1.png", many = dir() / "plane-n.png";
      ASSERT_EQ(runVoxlens(args + single.string()), 0);
      std::string err;
      ASSERT_EQ(mpirun(ranks, std::string(VOXLENS_BIN) + " " + args + many.string(), &err), 0) << err;
      const auto plain = pngPixels(single);
      EXPECT_GT(std::count_if(plain.begin(), plain.end(), [](unsigned char c) { return c > 20; }), long(plain.size() / 20))
          << "the view shows the bag";
      EXPECT_LE(largestDifference(pngPixels(many), plain), 1) << ranks << " ranks, orthographic " << orthographic;
    }
}

TEST_F(Mpi, AFailingRankEndsEveryRankWithOneErrorAndNoFile) {
  // Rank 1 is given a file that is not there (mpirun's several programs, one a rank).
  const fs::path out = dir() / "failed.png";
  const std::string render = std::string(VOXLENS_BIN) + " render ";
  std::string err;
  EXPECT_NE(mpirun(1, render + bag().string() + " -o " + out.string() + " : -np 1 " + render + (dir() / "gone.vdb").string() +
                          " -o " + out.string(), &err), 0);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_NE(err.find("voxlens: rank 1 of 2: " + (dir() / "gone.vdb").string() + ": no such file"), std::string::npos) << err;
  EXPECT_EQ(voxlensLines(err), 1) << err;
  // What is not distributed is refused by every rank, in one line.
  EXPECT_NE(mpirun(2, render + bag().string() + " --lens 80 60 --auto -o " + out.string(), &err), 0);
  EXPECT_NE(err.find("the lens (its bent rays cross the bricks in no single order) is not distributed"), std::string::npos) << err;
  EXPECT_EQ(voxlensLines(err), 1) << err;
  EXPECT_NE(mpirun(2, std::string(VOXLENS_BIN) + " info " + bag().string(), &err), 0);
  EXPECT_NE(err.find("voxlens info runs in one process"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(Mpi, RanksEstimateTheDensityOfOneProcess) {
  // A real tractogram (36,763 streamlines), whole and filtered by length.
  const fs::path tracts = sharedData("streamlines/stroke.trk.gz");
  for (const std::string options : {"--kde --resolution 128", "--kde --resolution 96 --radius 5 --min-length 40"}) {
    const fs::path single = dir() / "density-1.vdb";
    ASSERT_EQ(runVoxlens("ingest " + tracts.string() + " " + options + " -q -o " + single.string()), 0);
    const Volume one = readVolume(single);
    for (int ranks = 2; ranks <= 4; ++ranks) {
      const fs::path out = dir() / ("density-" + std::to_string(ranks) + ".vdb");
      std::string err;
      ASSERT_EQ(mpirun(ranks, std::string(VOXLENS_BIN) + " ingest " + tracts.string() + " " + options + " -q -o " + out.string(), &err), 0)
          << err;
      const Volume many = readVolume(out);
      EXPECT_EQ(many.info.dims, one.info.dims);
      EXPECT_EQ(many.grid->activeVoxelCount(), one.grid->activeVoxelCount()) << ranks << " ranks, " << options;
      // Voxel by voxel over both grids' voxels, and their sums.
      double sumOne = 0.0, sumMany = 0.0, worst = 0.0;
      const auto a = one.grid->getConstAccessor(), b = many.grid->getConstAccessor();
      for (auto v = one.grid->cbeginValueOn(); v; ++v) {
        sumOne += *v;
        worst = std::max(worst, double(std::abs(*v - b.getValue(v.getCoord()))));
      }
      for (auto v = many.grid->cbeginValueOn(); v; ++v) {
        sumMany += *v;
        worst = std::max(worst, double(std::abs(*v - a.getValue(v.getCoord()))));
      }
      EXPECT_NEAR(sumMany, sumOne, 1e-5 * sumOne) << ranks << " ranks, " << options;
      EXPECT_LE(worst, 1e-5 * one.info.valueMax) << ranks << " ranks, " << options;
    }
  }
  // A scan is ingested in one process only.
  std::string err;
  EXPECT_NE(mpirun(2, std::string(VOXLENS_BIN) + " ingest " + sharedData("volumes/ironProt.vtk").string() + " -o " +
                          (dir() / "scan.vdb").string(), &err), 0);
  EXPECT_NE(err.find("ingest of a scan runs in one process"), std::string::npos) << err;
  EXPECT_EQ(voxlensLines(err), 1) << err;
}
