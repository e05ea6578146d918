// Sort-last rendering without MPI: a volume split into bricks (Bricks.h), each brick's frame
// rendered over its blocks and a ghost layer (RenderSettings::brick), blended here front to
// back by the split's visibility order, against the frame of the whole volume: within the
// early-termination bound, and the same frame once the rays are marched again from the opacity
// in front of them (RenderSettings::startOpacity), as the ranks do.
#include "RenderTestUtil.h"
#include "TestUtil.h"

#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/render/RenderJob.h>
#include <voxlens/render/TransferFunction.h>
#include <voxlens/sparse/Bricks.h>

#include <gtest/gtest.h>

#include <random>

using namespace voxlens;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

/// The brick whose owned box holds p, found by testing every brick (half-open boxes).
int brickHolding(const BrickSplit& split, const Vec3d& p) {
  int found = -1;
  for (int b = 0; b < int(split.bricks.size()); ++b) {
    const openvdb::BBoxd box = split.ownedBox(b);
    bool in = true;
    for (int a = 0; a < 3; ++a) in = in && p[a] >= box.min()[a] && p[a] < box.max()[a];
    if (in) {
      EXPECT_EQ(found, -1) << "two bricks own one point";
      found = b;
    }
  }
  return found;
}

/// Front-to-back "over" of premultiplied frames, written out here.
Image composedFrontToBack(const std::vector<const Image*>& frames) {
  Image out(frames.front()->width, frames.front()->height);
  for (size_t n = 0; n < out.pixels.size(); ++n) {
    Rgba acc;
    for (const Image* frame : frames) {
      const Rgba& c = frame->pixels[n];
      const float clear = 1.0f - acc.a;
      acc = Rgba{acc.r + clear * c.r, acc.g + clear * c.g, acc.b + clear * c.b, acc.a + clear * c.a};
    }
    out.pixels[n] = acc;
  }
  return out;
}

double meanDifference(const Image& a, const Image& b) {
  double sum = 0.0;
  for (size_t n = 0; n < a.pixels.size(); ++n)
    sum += std::abs(a.pixels[n].r - b.pixels[n].r) + std::abs(a.pixels[n].g - b.pixels[n].g) + std::abs(a.pixels[n].b - b.pixels[n].b);
  return sum / double(3 * a.pixels.size());
}

}  // namespace

TEST(Bricks, SplitsShareTheActiveVoxelsAndOrderEveryRay) {
  // A 96 x 64 x 40 slab of blocks, denser towards +x.
  std::vector<BlockCount> blocks;
  std::uint64_t total = 0;
  for (int x = 0; x < 96; x += 8)
    for (int y = 0; y < 64; y += 8)
      for (int z = 0; z < 40; z += 8) {
        blocks.emplace_back(Coord(x, y, z), std::uint64_t(20 + 4 * x));
        total += std::uint64_t(20 + 4 * x);
      }
  std::mt19937 random(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int count = 1; count <= 5; ++count) {
    const BrickSplit split = splitIntoBricks(blocks, Coord(96, 64, 40), count);
    ASSERT_EQ(int(split.bricks.size()), count);
    std::uint64_t sum = 0, most = 0;
    for (const auto voxels : split.activeVoxels) {
      sum += voxels;
      most = std::max(most, voxels);
    }
    EXPECT_EQ(sum, total);
    // Balanced to within the coarsest slab a plane can move by (one layer of blocks).
    EXPECT_LT(double(most), 1.3 * double(total) / count) << count << " bricks";
    // Rays from random eyes meet the bricks, found point by point, in the split's order.
    for (int trial = 0; trial < 200; ++trial) {
      const Vec3d eye(-60 + 220 * unit(random), -60 + 180 * unit(random), -60 + 160 * unit(random));
      const Vec3d through(96 * unit(random), 64 * unit(random), 40 * unit(random));
      const std::vector<int> order = split.frontToBack(eye);
      std::vector<int> rank(static_cast<size_t>(count));
      for (int i = 0; i < count; ++i) rank[size_t(order[size_t(i)])] = i;
      int last = -1;
      for (double t = 0.0; t < 3.0; t += 0.002) {
        const Vec3d p = eye + (through - eye) * t;
        if (p.x() < 0 || p.y() < 0 || p.z() < 0 || p.x() >= 96 || p.y() >= 64 || p.z() >= 40) continue;
        const int b = brickHolding(split, p);
        ASSERT_GE(b, 0);
        EXPECT_GE(rank[size_t(b)], last) << "eye " << eye << " meets brick " << b << " out of order";
        last = rank[size_t(b)];
      }
    }
  }
  EXPECT_NE(test::errorOf([] { splitIntoBricks({}, Coord(8), 0); }).find("1 or more bricks"), std::string::npos);
}

TEST(Bricks, FramesOfBricksBlendedInOrderAreTheWholeFrame) {
  const Volume whole = synthBaggage(128);
  const TransferFunction tf = namedTransferFunction("baggage", std::nullopt, whole.info);
  Raycaster raycaster(whole);
  raycaster.setTransferFunction(tf);
  RenderSettings settings;
  settings.width = 161;
  settings.height = 121;
  settings.step = 1.0;
  const SampledValues values = sampledValues(*whole.grid);
  for (int count : {2, 3, 4}) {
    const BrickSplit split = splitIntoBricks(activeBlockCounts(*whole.grid), whole.info.dims, count);
    std::vector<Volume> bricks;
    for (int b = 0; b < count; ++b) {
      Volume brick = whole;
      brick.grid = whole.grid->deepCopy();
      openvdb::CoordBBox owned = split.bricks[size_t(b)];
      owned.expand(1);
      keepBlocksMeeting(brick, owned);
      EXPECT_LT(brick.grid->activeVoxelCount(), whole.grid->activeVoxelCount());
      bricks.push_back(std::move(brick));
    }
    // Views from around the bag, and one from an eye on the root split's plane: the middle
    // column or row of its rays (odd frame sides) runs in the plane.
    std::vector<Camera> cameras = {Camera::fitted(raycaster.worldBounds(), 30, 20), Camera::fitted(raycaster.worldBounds(), 200, -40),
                                   Camera::fitted(raycaster.worldBounds(), 95, 5)};
    Camera alongPlane = Camera::fitted(raycaster.worldBounds(), 0, 0);
    const int axis = split.nodes[0].axis;
    Vec3d target = whole.grid->worldToIndex(alongPlane.target);
    target[axis] = split.nodes[0].plane;
    alongPlane.target = whole.grid->indexToWorld(target);
    alongPlane.orientation = axis == 2 ? openvdb::math::Quatd(Vec3d(1, 0, 0), M_PI / 2) : openvdb::math::Quatd::identity();
    cameras.push_back(alongPlane);
    float reversedDifference = 0.0f;
    for (const Camera& camera : cameras)
      for (const float termination : {settings.earlyTermination, 0.995f}) {
        RenderSettings frameSettings = settings;
        frameSettings.earlyTermination = termination;
        const Image plain = raycaster.render(camera, frameSettings);
        std::vector<Image> frames;
        for (int b = 0; b < count; ++b) {
          Raycaster part(bricks[size_t(b)], values);
          part.setTransferFunction(tf);
          RenderSettings brickSettings = frameSettings;
          brickSettings.brick = split.ownedBox(b);
          frames.push_back(part.render(camera, brickSettings));
        }
        std::vector<const Image*> ordered;
        for (int b : split.frontToBack(bricks[0].grid->transform().worldToIndex(camera.eye()))) ordered.push_back(&frames[size_t(b)]);
        const Image composed = composedFrontToBack(ordered);
        // Every sample is taken once, by one brick; what remains is early ray termination,
        // which each brick applies to its own opacity: a ray the whole volume ends at opacity
        // `termination` may still get up to 1 - termination of opacity from the bricks behind,
        // and of colour that times the brightest a sample's light makes it.
        const Shading& light = settings.shading;
        const float bound = (1.0f - termination) * (light.ambient + light.diffuse + light.specular);
        EXPECT_LE(test::maxDifference(composed, plain), bound) << count << " bricks, eye " << camera.eye();
        EXPECT_LT(meanDifference(composed, plain), 0.05f / 255.0f) << count << " bricks, eye " << camera.eye();
        // Marched again from the opacity in front of them (RenderSettings::startOpacity), the
        // pixels whose ray ends in or before a brick end where the whole ray ends: the same frame.
        std::vector<Image> ended;
        std::vector<float> front(plain.pixels.size(), 1.0f);  // transmittance of the bricks before
        for (const Image* frame : ordered) {
          const int b = int(frame - frames.data());
          std::vector<float> start(front.size(), 1.0f);
          for (size_t n = 0; n < front.size(); ++n) {
            const float a = frame->pixels[n].a;
            if (front[n] < 1.0f && (1.0f - front[n] >= termination || 1.0f - front[n] * (1.0f - a) >= termination))
              start[n] = 1.0f - front[n];
          }
          Raycaster part(bricks[size_t(b)], values);
          part.setTransferFunction(tf);
          RenderSettings again = frameSettings;
          again.brick = split.ownedBox(b);
          again.startOpacity = &start;
          const Image marched = part.render(camera, again);
          Image own = *frame;
          for (size_t n = 0; n < front.size(); ++n) {
            front[n] *= 1.0f - frame->pixels[n].a;
            if (start[n] >= 1.0f) continue;
            const Rgba& p = marched.pixels[n];
            const float clear = 1.0f - start[n];
            own.pixels[n] = p.a > start[n] ? Rgba{p.r / clear, p.g / clear, p.b / clear, (p.a - start[n]) / clear} : Rgba{};
          }
          ended.push_back(std::move(own));
        }
        std::vector<const Image*> endedInOrder;
        for (const Image& frame : ended) endedInOrder.push_back(&frame);
        EXPECT_LE(test::maxDifference(composedFrontToBack(endedInOrder), plain), 1e-5f) << count << " bricks, eye " << camera.eye();
        // In the wrong order the bricks do not make the frame where they overlap on screen.
        std::reverse(ordered.begin(), ordered.end());
        reversedDifference = std::max(reversedDifference, test::maxDifference(composedFrontToBack(ordered), plain));
      }
    EXPECT_GT(reversedDifference, 0.1f) << count << " bricks";
  }
}
