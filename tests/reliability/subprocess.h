// Runs a tool as a child process for the fault tests: with a time bound (the child is killed
// with SIGKILL when it runs past it) or killed on purpose after a delay. stdout and stderr go to
// files so a chatty child never blocks on a full pipe. POSIX only (fork, execv, waitpid).
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace vessel::reliability {

struct ProcessResult {
  bool exited = false;      // ended by exit(): exit_code is valid
  int exit_code = -1;
  bool signaled = false;    // ended by a signal (ours or its own)
  int signal = 0;
  bool killed_by_us = false;  // we sent SIGKILL (time bound reached or kill_after)
  double seconds = 0.0;     // wall time until it ended
  std::string stderr_text;
};

inline std::string read_text_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs argv[0] with argv. If kill_after_s >= 0 the child is sent SIGKILL after that long (if it
// is still running); otherwise after time_bound_s. If `kill_when` is given, it is polled about
// every 0.2 ms and the child is killed as soon as it returns true. stderr is kept in `stderr_path`.
inline ProcessResult run_process(const std::vector<std::string>& argv, double time_bound_s, double kill_after_s,
                                 const std::string& stderr_path, const std::function<bool()>& kill_when = {}) {
  ProcessResult result;
  const auto start = std::chrono::steady_clock::now();
  const pid_t pid = ::fork();
  if (pid < 0) return result;
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    const int err = ::open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (null >= 0) ::dup2(null, 1);
    if (err >= 0) ::dup2(err, 2);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  const double limit = kill_after_s >= 0 ? kill_after_s : time_bound_s;
  int status = 0;
  for (;;) {
    const pid_t done = ::waitpid(pid, &status, WNOHANG);
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (done == pid) {
      result.seconds = elapsed;
      break;
    }
    if (elapsed >= limit || (kill_when && kill_when())) {
      ::kill(pid, SIGKILL);
      result.killed_by_us = true;
      ::waitpid(pid, &status, 0);
      result.seconds = elapsed;
      break;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(kill_when ? 200 : 2000));
  }
  if (WIFEXITED(status)) {
    result.exited = true;
    result.exit_code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    result.signaled = true;
    result.signal = WTERMSIG(status);
  }
  result.stderr_text = read_text_file(stderr_path);
  return result;
}

}  // namespace vessel::reliability
