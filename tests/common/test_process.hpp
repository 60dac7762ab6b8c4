// The `rubble` binary (RUBBLE_BINARY) in a child process, for the CLI tests: stdout to
// /dev/null, stderr to a file, optional resource limits, and how the child ended.
#pragma once

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <string>
#include <vector>

#include "common/test_files.hpp"

namespace rubble::test {

// Limits set in the child before it runs `rubble`, in bytes; 0 = none.
struct ChildLimits {
  // RLIMIT_FSIZE with SIGXFSZ ignored (as `ulimit -f` in a shell that traps XFSZ): a write
  // beyond it fails with EFBIG, as on a full device.
  long file_size = 0;
  long address_space = 0;  // RLIMIT_AS: an allocation beyond it fails
};

struct ChildExit {
  int code = -1;  // exit status; -1 when killed by a signal
  int signal = 0;
  std::string err;  // stderr
};

// Starts `rubble args...` with stderr to `err`; returns the child's pid.
inline pid_t SpawnRubble(const std::vector<std::string>& args, const std::filesystem::path& err,
                         ChildLimits limits = {}) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 2);
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    if (limits.file_size > 0) {
      std::signal(SIGXFSZ, SIG_IGN);
      struct rlimit lim {};
      lim.rlim_cur = lim.rlim_max = static_cast<rlim_t>(limits.file_size);
      ::setrlimit(RLIMIT_FSIZE, &lim);
    }
    if (limits.address_space > 0) {
      struct rlimit lim {};
      lim.rlim_cur = lim.rlim_max = static_cast<rlim_t>(limits.address_space);
      ::setrlimit(RLIMIT_AS, &lim);
    }
    std::string binary = RUBBLE_BINARY;
    std::vector<std::string> copy = args;
    std::vector<char*> argv{binary.data()};
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(binary.c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

// Reaps the child `pid` and reads its stderr from `err`.
inline ChildExit WaitRubble(pid_t pid, const std::filesystem::path& err) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  ChildExit e;
  if (WIFEXITED(status)) e.code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) e.signal = WTERMSIG(status);
  e.err = ReadText(err);
  return e;
}

// Runs `rubble args...` to its end, stderr to `dir`/stderr.txt.
inline ChildExit RunRubble(const std::vector<std::string>& args, const std::filesystem::path& dir,
                           ChildLimits limits = {}) {
  const std::filesystem::path err = dir / "stderr.txt";
  return WaitRubble(SpawnRubble(args, err, limits), err);
}

}  // namespace rubble::test
