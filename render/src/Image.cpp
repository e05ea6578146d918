#include <voxlens/render/Image.h>
#include <voxlens/sparse/Volume.h>

#include <png.h>

#include <algorithm>
#include <cstdio>
#include <string>

namespace voxlens {

std::vector<unsigned char> encodePng(const Image& image, const Rgba& background) {
  if (image.width <= 0 || image.height <= 0) throw Error("cannot encode an empty image as PNG");
  std::vector<png_byte> rgb(size_t(image.width) * size_t(image.height) * 3);
  for (size_t n = 0; n < image.pixels.size(); ++n) {
    const Rgba& p = image.pixels[n];  // premultiplied: over the background
    rgb[3 * n + 0] = toByte(p.r + (1.0f - p.a) * background.r);
    rgb[3 * n + 1] = toByte(p.g + (1.0f - p.a) * background.g);
    rgb[3 * n + 2] = toByte(p.b + (1.0f - p.a) * background.b);
  }
  std::vector<unsigned char> bytes;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw Error("PNG encoding failed");
  }
  png_set_write_fn(
      png, &bytes,
      [](png_structp png, png_bytep data, png_size_t length) {
        auto* out = static_cast<std::vector<unsigned char>*>(png_get_io_ptr(png));
        out->insert(out->end(), data, data + length);
      },
      nullptr);
  png_set_IHDR(png, info, png_uint_32(image.width), png_uint_32(image.height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < image.height; ++y) png_write_row(png, rgb.data() + size_t(y) * size_t(image.width) * 3);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return bytes;
}

void writePng(const Image& image, const std::filesystem::path& path, const Rgba& background) {
  if (image.width <= 0 || image.height <= 0) throw errorAbout(path.string(), "empty image");
  const std::vector<unsigned char> bytes = encodePng(image, background);
  writeFileAtomically(path, [&](const std::filesystem::path& tmp) {
    FILE* file = std::fopen(tmp.c_str(), "wb");
    if (!file) throw errorAbout(path.string(), "cannot open for writing");
    const bool written = std::fwrite(bytes.data(), 1, bytes.size(), file) == bytes.size();
    if (std::fclose(file) != 0 || !written) throw errorAbout(path.string(), "cannot write");
  });
}

void writeFrameSequence(const std::filesystem::path& folder, int count, const std::function<Image(int)>& render,
                        const std::function<void(int, int)>& progress) {
  namespace fs = std::filesystem;
  if (count < 1) throw errorAbout(folder.string(), "a frame sequence needs at least one frame");
  std::error_code ec;
  const fs::path parent = folder.parent_path().empty() ? fs::path(".") : folder.parent_path();
  if (!fs::is_directory(parent, ec)) throw errorAbout(folder.string(), "its parent folder " + parent.string() + " does not exist");
  if (fs::exists(folder, ec) && !fs::is_directory(folder, ec)) throw errorAbout(folder.string(), "is a file, not a folder for frames");
  const bool made = fs::create_directory(folder, ec);
  if (ec) throw errorAbout(folder.string(), "cannot make the folder: " + ec.message());
  const int digits = std::max(3, int(std::to_string(count - 1).size()));
  std::vector<fs::path> written;
  try {
    for (int k = 0; k < count; ++k) {
      std::string index = std::to_string(k);
      index.insert(0, size_t(digits) - index.size(), '0');
      const fs::path frame = folder / ("frame-" + index + ".png");
      writePng(render(k), frame);
      written.push_back(frame);
      if (progress) progress(k + 1, count);
    }
  } catch (...) {
    for (const fs::path& frame : written) fs::remove(frame, ec);
    if (made) fs::remove(folder, ec);
    throw;
  }
}

Image sideBySide(const Image& left, const Image& right) {
  Image out(left.width + right.width, std::max(left.height, right.height));
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x) {
      const Image& src = x < left.width ? left : right;
      const int sx = x < left.width ? x : x - left.width;
      if (y >= src.height) continue;
      out.at(x, y) = src.at(sx, y);
      out.depth[size_t(y) * size_t(out.width) + size_t(x)] = src.depth[size_t(y) * size_t(src.width) + size_t(sx)];
    }
  return out;
}

}  // namespace voxlens
