#include "TextFile.h"

#include <voxlens/sparse/Error.h>

#include <zlib.h>

#include <fstream>
#include <unistd.h>

namespace voxlens::ingest_internal {

namespace fs = std::filesystem;

namespace {

std::size_t halfOfMemory() {
  return std::size_t(::sysconf(_SC_PHYS_PAGES)) * std::size_t(::sysconf(_SC_PAGESIZE)) / 2;
}

std::string inflateGzip(const std::string& file, const std::string& compressed) {
  z_stream zs{};
  if (inflateInit2(&zs, 15 + 16) != Z_OK) throw errorAbout(file, "cannot start zlib");
  std::string out;
  std::string chunk(1 << 20, '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(compressed.data()));
  zs.avail_in = uInt(compressed.size());
  int status = Z_OK;
  while (status != Z_STREAM_END) {
    zs.next_out = reinterpret_cast<Bytef*>(chunk.data());
    zs.avail_out = uInt(chunk.size());
    status = inflate(&zs, Z_NO_FLUSH);
    if (status != Z_OK && status != Z_STREAM_END) {
      const std::string why = status == Z_BUF_ERROR ? "truncated gzip data" : std::string("corrupt gzip data (zlib: ") + (zs.msg ? zs.msg : "error") + ")";
      inflateEnd(&zs);
      throw errorAbout(file, why);
    }
    out.append(chunk.data(), chunk.size() - zs.avail_out);
    if (out.size() > halfOfMemory()) {
      inflateEnd(&zs);
      throw errorAbout(file, "gzip data inflates to more than half of this machine's memory");
    }
  }
  inflateEnd(&zs);
  return out;
}

}  // namespace

std::string readWholeFile(const fs::path& path) {
  const std::string file = path.string();
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw errorAbout(file, "is a folder, not a file");
  if (!fs::is_regular_file(path, ec)) throw errorAbout(file, "no such file");
  const auto size = fs::file_size(path, ec);
  if (ec) throw errorAbout(file, "cannot read its size");
  if (size == 0) throw errorAbout(file, "is empty");
  if (size > halfOfMemory()) throw errorAbout(file, "is larger than half of this machine's memory");
  std::ifstream in(path, std::ios::binary);
  std::string bytes(size, '\0');
  if (!in.read(bytes.data(), std::streamsize(size))) throw errorAbout(file, "cannot read it");
  const bool gzip = bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f && static_cast<unsigned char>(bytes[1]) == 0x8b;
  if (!gzip) return bytes;
  std::string inflated = inflateGzip(file, bytes);
  if (inflated.empty()) throw errorAbout(file, "is empty once inflated");
  return inflated;
}

}  // namespace voxlens::ingest_internal
