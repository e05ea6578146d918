#include <voxlens/sparse/Sandbox.h>

#include <csignal>
#include <cstring>
#include <sys/wait.h>
#include <unistd.h>

namespace voxlens {

#ifdef VOXLENS_TRIAL_PARSE_IN_PROCESS
// Fuzz builds: the caller's own parse, which follows, runs the same code in-process.
void trialParseInChild(const std::string&, const std::function<void()>&) {}
#else
void trialParseInChild(const std::string& what, const std::function<void()>& parse) {
  int channel[2];
  if (::pipe(channel) != 0) throw errorAbout(what, "cannot create a pipe for the trial parse");
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(channel[0]);
    ::close(channel[1]);
    throw errorAbout(what, "cannot fork for the trial parse");
  }
  if (child == 0) {
    ::close(channel[0]);
    int status = 0;
    std::string message;
    try {
      parse();
    } catch (const std::exception& e) {
      message = e.what();
      status = 1;
    }
    if (!message.empty()) (void)!::write(channel[1], message.data(), message.size());
    ::close(channel[1]);
    ::_exit(status);  // no atexit handlers or static destructors in the child
  }
  ::close(channel[1]);
  std::string message;
  char buffer[512];
  for (ssize_t n; (n = ::read(channel[0], buffer, sizeof buffer)) > 0;) message.append(buffer, size_t(n));
  ::close(channel[0]);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {}
  if (WIFSIGNALED(status))
    throw errorAbout(what, "corrupt file: the parser crashed on it (" + std::string(strsignal(WTERMSIG(status))) + ")");
  if (WIFEXITED(status) && WEXITSTATUS(status) != 0)
    throw Error(message.empty() ? what + ": cannot be parsed" : message);
}
#endif

}  // namespace voxlens
