/// @file Footprint.h
/// @brief Where on the image the blocks a skip map may show can lie: tiles of pixels, covered
/// from the projected corners of each block's box. A straight ray through a pixel of no covered
/// tile meets no cell that can be visible, so it is not marched: its composite is the one of a
/// ray that samples nothing. Thin and sparse scans gain most: most of the CT phantom's outline
/// on the image shows air and soft tissue under a bone preset.
#pragma once

#include "SkipMap.h"

#include <voxlens/render/Camera.h>

#include <cstdint>
#include <vector>

namespace voxlens::render_internal {

class Footprint {
 public:
  static constexpr int kTile = 4;  // pixels on a tile's side

  /// No tile of a width x height image under `camera` covered yet.
  Footprint(const Camera& camera, int width, int height);

  /// Covers the tiles that the blocks of `map` (those not found empty) of `blocks` cover: all of
  /// them when a block lies partly behind the eye.
  void cover(const VolumeBlocks& blocks, const SkipMap& map);

  /// Whether a ray through (px, py), a pixel position on the image, may meet a visible cell.
  bool covers(double px, double py) const {
    if (everywhere_) return true;
    const int tx = int(px) / kTile, ty = int(py) / kTile;
    return unsigned(tx) >= unsigned(tilesX_) || unsigned(ty) >= unsigned(tilesY_) || tiles_[size_t(ty) * size_t(tilesX_) + size_t(tx)];
  }

 private:
  Camera camera_;
  int width_, height_;
  int tilesX_ = 0, tilesY_ = 0;
  bool everywhere_ = false;
  std::vector<std::uint8_t> tiles_;
};

}  // namespace voxlens::render_internal
