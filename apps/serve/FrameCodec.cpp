#include "FrameCodec.h"

#include <voxlens/sparse/Error.h>

#include <turbojpeg.h>

#include <memory>
#include <vector>

namespace voxlens::serve {

std::string encodeJpeg(const Image& image, int quality) {
  // Premultiplied colour over black is the colour itself, as encodePng composites it.
  std::vector<unsigned char> rgb(std::size_t(image.width) * std::size_t(image.height) * 3);
  for (std::size_t i = 0; i < image.pixels.size(); ++i) {
    rgb[3 * i] = toByte(image.pixels[i].r);
    rgb[3 * i + 1] = toByte(image.pixels[i].g);
    rgb[3 * i + 2] = toByte(image.pixels[i].b);
  }
  const std::unique_ptr<void, int (*)(tjhandle)> encoder(tjInitCompress(), tjDestroy);
  if (!encoder) throw Error("cannot start the JPEG encoder");
  unsigned char* jpeg = nullptr;
  unsigned long size = 0;
  if (tjCompress2(encoder.get(), rgb.data(), image.width, 0, image.height, TJPF_RGB, &jpeg, &size, TJSAMP_420, quality,
                  TJFLAG_FASTDCT) != 0) {
    tjFree(jpeg);
    throw Error(std::string("cannot encode a frame as JPEG: ") + tjGetErrorStr2(encoder.get()));
  }
  std::string bytes(reinterpret_cast<const char*>(jpeg), size);
  tjFree(jpeg);
  return bytes;
}

}  // namespace voxlens::serve
