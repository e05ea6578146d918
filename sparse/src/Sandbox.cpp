#include <voxlens/sparse/Sandbox.h>

#include <poll.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>

namespace voxlens {

#ifdef VOXLENS_TRIAL_PARSE_IN_PROCESS
// Fuzz builds: the caller's own parse, which follows, runs the same code in-process.
void trialParseInChild(const std::string&, const std::function<void()>&) {}
#else
namespace {

/// How long a trial parse may take: a minute, and a second more for every 20 MB of the file (or
/// the folder's first level) it reads, at far below a disk's speed.
int patienceSeconds(const std::string& what) {
  namespace fs = std::filesystem;
  std::error_code ec;
  std::uintmax_t bytes = 0;
  if (fs::is_directory(what, ec)) {
    for (const auto& entry : fs::directory_iterator(what, ec))
      if (entry.is_regular_file(ec)) bytes += entry.file_size(ec);
  } else if (fs::is_regular_file(what, ec)) {
    bytes = fs::file_size(what, ec);
  }
  return 60 + int(bytes / (20u << 20));
}

enum class Trial { Done, Late };

/// One trial: the child's exit status and message, or Late when it did not finish in time (it is
/// killed then). A child forked from a process whose other threads hold locks (render threads,
/// thread pools) can deadlock on one; a second trial, at another moment, does not.
Trial runTrial(const std::string& what, const std::function<void()>& parse, int patience, int& status, std::string& message) {
  int channel[2];
  if (::pipe(channel) != 0) throw errorAbout(what, "cannot create a pipe for the trial parse");
  const pid_t parent = ::getpid();
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(channel[0]);
    ::close(channel[1]);
    throw errorAbout(what, "cannot fork for the trial parse");
  }
  if (child == 0) {
    // A child left waiting (on a lock another thread held at the fork) dies with its parent,
    // rather than outlive it holding the parent's output open.
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(1);
    ::close(channel[0]);
    int exitStatus = 0;
    std::string error;
    try {
      parse();
    } catch (const std::exception& e) {
      error = e.what();
      exitStatus = 1;
    }
    if (!error.empty()) (void)!::write(channel[1], error.data(), error.size());
    ::close(channel[1]);
    ::_exit(exitStatus);  // no atexit handlers or static destructors in the child
  }
  ::close(channel[1]);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(patience);
  bool late = false;
  char buffer[512];
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    pollfd ready{channel[0], POLLIN, 0};
    const int polled = left > 0 ? ::poll(&ready, 1, int(left)) : 0;
    if (polled < 0 && errno == EINTR) continue;
    if (polled <= 0) {
      late = true;
      ::kill(child, SIGKILL);
      break;
    }
    const ssize_t n = ::read(channel[0], buffer, sizeof buffer);
    if (n <= 0) break;
    message.append(buffer, size_t(n));
  }
  ::close(channel[0]);
  while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {}
  return late ? Trial::Late : Trial::Done;
}

}  // namespace

void trialParseInChild(const std::string& what, const std::function<void()>& parse) {
  const int patience = patienceSeconds(what);
  int status = 0;
  std::string message;
  if (runTrial(what, parse, patience, status, message) == Trial::Late) {
    message.clear();
    if (runTrial(what, parse, patience, status, message) == Trial::Late)
      throw errorAbout(what, "the trial parse in a child process did not finish in " + std::to_string(patience) + " s, twice");
  }
  if (WIFSIGNALED(status))
    throw errorAbout(what, "corrupt file: the parser crashed on it (" + std::string(strsignal(WTERMSIG(status))) + ")");
  if (WIFEXITED(status) && WEXITSTATUS(status) != 0)
    throw Error(message.empty() ? what + ": cannot be parsed" : message);
}
#endif

}  // namespace voxlens
