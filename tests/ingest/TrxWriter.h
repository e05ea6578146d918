/// @file TrxWriter.h
/// @brief TRX files written here for the tests, with libzip, from the spec's layout: a zip of
/// header.json, positions.3.<dtype> and offsets.<dtype>.
#pragma once

#include <gtest/gtest.h>
#include <zip.h>

#include <filesystem>
#include <string>
#include <vector>

namespace voxlens::test {

/// Members as name -> bytes, zipped (deflated) into path.
inline void writeZip(const std::filesystem::path& path, const std::vector<std::pair<std::string, std::string>>& members) {
  int error = 0;
  zip_t* archive = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &error);
  ASSERT_NE(archive, nullptr) << path;
  for (const auto& [name, bytes] : members) {
    zip_source_t* source = zip_source_buffer(archive, bytes.data(), bytes.size(), 0);
    ASSERT_GE(zip_file_add(archive, name.c_str(), source, ZIP_FL_OVERWRITE), 0) << name;
  }
  ASSERT_EQ(zip_close(archive), 0) << path;
}

/// Little-endian bytes of a vector of numbers.
template <typename T>
std::string bytesOf(const std::vector<T>& values) {
  return std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
}

inline std::string trxHeader(std::size_t vertices, std::size_t streamlines) {
  return R"({"DIMENSIONS": [100, 120, 90], "VOXEL_TO_RASMM": [[-2, 0, 0, 90], [0, 2, 0, -126], [0, 0, 2, -72], [0, 0, 0, 1]],
            "NB_VERTICES": )" + std::to_string(vertices) + R"(, "NB_STREAMLINES": )" + std::to_string(streamlines) + "}";
}

}  // namespace voxlens::test
