// Measurement helpers for the benchmarks: each timed run happens in a forked child so that its
// peak RSS is its own; results are reported as min and median over the runs.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <string>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace voxlens::bench {

struct Measurement {
  std::string name;
  std::vector<double> seconds;
  double peakRssMiB = 0.0;
  double min() const { return *std::min_element(seconds.begin(), seconds.end()); }
  double median() const {
    auto s = seconds;
    std::sort(s.begin(), s.end());
    return s[s.size() / 2];
  }
};

/// Runs body `runs` times, each in a fresh child process; the child reports its wall time.
inline Measurement measure(const std::string& name, int runs, const std::function<void()>& body) {
  Measurement m;
  m.name = name;
  for (int r = 0; r < runs; ++r) {
    int channel[2];
    if (::pipe(channel) != 0) std::perror("pipe");
    const pid_t child = ::fork();
    if (child == 0) {
      ::close(channel[0]);
      const auto start = std::chrono::steady_clock::now();
      body();
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      (void)!::write(channel[1], &s, sizeof s);
      ::_exit(0);
    }
    ::close(channel[1]);
    double s = 0.0;
    (void)!::read(channel[0], &s, sizeof s);
    ::close(channel[0]);
    int status = 0;
    rusage usage{};
    ::wait4(child, &status, 0, &usage);
    m.seconds.push_back(s);
    m.peakRssMiB = std::max(m.peakRssMiB, double(usage.ru_maxrss) / 1024.0);
  }
  return m;
}

/// Runs body once untimed, then `runs` timed times, all in this process: the steady state a
/// program that meshes or renders again and again sees (no peak RSS of its own).
inline Measurement measureWarm(const std::string& name, int runs, const std::function<void()>& body) {
  Measurement m;
  m.name = name;
  body();
  for (int r = 0; r < runs; ++r) {
    const auto start = std::chrono::steady_clock::now();
    body();
    m.seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  return m;
}

}  // namespace voxlens::bench
