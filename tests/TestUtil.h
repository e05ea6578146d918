// Helpers shared by the tests: temporary folders, the shared data path, running the CLI.
#pragma once

#include <voxlens/ingest/Ingest.h>
#include <voxlens/sparse/Error.h>

#include <gtest/gtest.h>

#include <functional>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>
#include <unistd.h>

namespace voxlens::test {

namespace fs = std::filesystem;

inline fs::path sharedData(const std::string& relative) {
  const char* env = std::getenv("VOXLENS_SHARED_DATA");
  const fs::path path = fs::path(env ? env : VOXLENS_SHARED_DATA) / relative;
  if (!fs::exists(path)) ADD_FAILURE() << "shared test data missing: " << path;
  return path;
}

/// A fresh folder removed when the test ends.
class TempDir {
 public:
  TempDir() {
    static int counter = 0;
    path_ = fs::temp_directory_path() /
            ("voxlens-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { std::error_code ec; fs::remove_all(path_, ec); }
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

inline void writeBytes(const fs::path& path, const void* data, size_t size) {
  std::ofstream out(path, std::ios::binary);
  out.write(static_cast<const char*>(data), std::streamsize(size));
}

inline void writeText(const fs::path& path, const std::string& text) { writeBytes(path, text.data(), text.size()); }

inline std::vector<char> readBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(in), {});
}

/// Every voxel of a decoded scan as floats, x fastest.
inline std::vector<float> scanValues(const Scan& scan) {
  std::vector<float> values(size_t(scan.dims.x()) * scan.dims.y() * scan.dims.z());
  scan.source().fill(0, scan.dims.z(), values.data());
  return values;
}

/// The message of the voxlens::Error that f throws, or "no error".
inline std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

/// Runs a shell command line; returns the exit code, fills stdout and stderr.
inline int runCommand(const std::string& command, std::string* out = nullptr, std::string* err = nullptr) {
  TempDir dir;
  const std::string cmd = command + " >" + (dir / "out").string() + " 2>" + (dir / "err").string();
  const int status = std::system(cmd.c_str());
  auto slurp = [](const fs::path& p) { auto b = readBytes(p); return std::string(b.begin(), b.end()); };
  if (out) *out = slurp(dir / "out");
  if (err) *err = slurp(dir / "err");
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// Runs the voxlens CLI with arguments; returns the exit code, fills stdout and stderr.
inline int runVoxlens(const std::string& args, std::string* out = nullptr, std::string* err = nullptr) {
  return runCommand(std::string(VOXLENS_BIN) + " " + args, out, err);
}

}  // namespace voxlens::test
