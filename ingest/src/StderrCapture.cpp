#include "StderrCapture.h"

#include <unistd.h>

namespace voxlens::ingest_internal {

namespace {
constexpr size_t kMostLines = 64;
}  // namespace

StderrCapture::StderrCapture() {
  // Without a temporary file (a full disk) nothing is captured and stderr stays as it is.
  file_ = std::tmpfile();
  if (!file_) return;
  std::fflush(stderr);
  saved_ = ::dup(STDERR_FILENO);
  if (saved_ < 0 || ::dup2(::fileno(file_), STDERR_FILENO) < 0) {
    if (saved_ >= 0) ::close(saved_);
    saved_ = -1;
    std::fclose(file_);
    file_ = nullptr;
  }
}

StderrCapture::~StderrCapture() {
  restore();
  if (file_) std::fclose(file_);
}

void StderrCapture::restore() {
  if (saved_ < 0) return;
  std::fflush(stderr);
  ::dup2(saved_, STDERR_FILENO);
  ::close(saved_);
  saved_ = -1;
}

std::vector<std::string> StderrCapture::lines() {
  restore();
  std::vector<std::string> out;
  if (!file_) return out;
  std::rewind(file_);
  std::string line;
  // A library that floods stderr is cut short: the first lines say what it complains of.
  for (int c; out.size() < kMostLines && (c = std::fgetc(file_)) != EOF;) {
    if (c != '\n') {
      line += char(c);
      continue;
    }
    if (!line.empty()) out.push_back(line);
    line.clear();
  }
  if (!line.empty() && out.size() < kMostLines) out.push_back(line);
  std::fclose(file_);
  file_ = nullptr;
  return out;
}

}  // namespace voxlens::ingest_internal
