/// @file FrameCodec.h
/// @brief Frames as `voxlens serve` sends them: JPEG while the view moves (small and quick to
/// encode), PNG once it rests (lossless: the very pixels `voxlens render` writes).
#pragma once

#include <voxlens/render/Image.h>

#include <string>

namespace voxlens::serve {

/// The image composited over black, as the bytes of a baseline JPEG file (libjpeg-turbo).
/// @throw Error when the encoder fails.
std::string encodeJpeg(const Image& image, int quality);

}  // namespace voxlens::serve
