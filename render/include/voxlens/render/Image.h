/// @file Image.h
/// @brief RGBA float images with per-pixel depth, and PNG output.
#pragma once

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <vector>

namespace voxlens {

struct Rgba {
  float r = 0, g = 0, b = 0, a = 0;
};

/// A rendered frame: premultiplied RGBA in [0,1] and the depth (world distance from the eye)
/// of each pixel's first visible sample, infinity where nothing is visible.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<Rgba> pixels;
  std::vector<float> depth;

  Image() = default;
  Image(int w, int h)
      : width(w), height(h), pixels(size_t(w) * size_t(h)),
        depth(size_t(w) * size_t(h), std::numeric_limits<float>::infinity()) {}
  /// Gives the image a new size, keeping its memory where it suffices: fresh memory costs page
  /// faults, and the viewer's frames change size with their resolution scale. The values of
  /// the pixels kept are unspecified.
  void resize(int w, int h) {
    width = w;
    height = h;
    pixels.resize(size_t(w) * size_t(h));
    depth.resize(size_t(w) * size_t(h));
  }
  Rgba& at(int x, int y) { return pixels[size_t(y) * size_t(width) + size_t(x)]; }
  const Rgba& at(int x, int y) const { return pixels[size_t(y) * size_t(width) + size_t(x)]; }
};

/// A channel value in [0, 1] (clamped) as 8 bits, rounded to nearest (the PNGs' quantisation).
inline std::uint8_t toByte(float v) { return std::uint8_t(std::min(std::max(v, 0.0f), 1.0f) * 255.0f + 0.5f); }

/// The image composited over a background colour, as the bytes of an 8-bit RGB PNG file.
std::vector<unsigned char> encodePng(const Image& image, const Rgba& background = {0, 0, 0, 1});

/// Composites the image over a background colour and writes an 8-bit RGB PNG, atomically.
/// @throw Error naming the path if it cannot be written.
void writePng(const Image& image, const std::filesystem::path& path, const Rgba& background = {0, 0, 0, 1});

/// @brief Writes `count` frames as FOLDER/frame-000.png, frame-001.png, ... (as many digits as
/// the last index needs, at least 3), frame k being render(k). The folder is made where missing
/// (its parent must exist). Each frame is written atomically; when one fails, the frames this
/// call wrote are removed, so a sequence is whole or absent. `progress` hears each frame written.
/// @throw Error naming the folder or the frame.
void writeFrameSequence(const std::filesystem::path& folder, int count, const std::function<Image(int)>& render,
                        const std::function<void(int written, int count)>& progress = {});

/// Two images side by side (left, right), for stereo pairs.
Image sideBySide(const Image& left, const Image& right);

}  // namespace voxlens
