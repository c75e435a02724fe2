#pragma once
// ChildProcess: a program started by a multi-process test or by ioct-demo, with its stdin on a pipe (for
// the simulators' run-time commands) and stdout+stderr in a log file. Stopped with SIGTERM (then SIGKILL)
// on destruction; it also gets SIGTERM when the starting process dies (Linux PR_SET_PDEATHSIG).

#include <sys/types.h>

#include <chrono>
#include <string>
#include <vector>

namespace ioct::tools {

class ChildProcess {
 public:
  /// Starts `program` with `arguments`; throws std::runtime_error when it cannot be started.
  ChildProcess(const std::string& program, const std::vector<std::string>& arguments,
               const std::string& log_path);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  /// Writes `line` + '\n' to the child's stdin.
  void Send(const std::string& line);
  /// Waits until the log contains `text` at or after byte `from` (e.g. a log_size() taken before a
  /// command, to wait for its answer); false on timeout or when the child exited.
  bool WaitForLog(const std::string& text, std::chrono::milliseconds timeout, std::size_t from = 0) const;
  /// Bytes in the log so far.
  std::size_t log_size() const;
  /// SIGTERM, then waits up to `timeout` (SIGKILL after). Returns the exit status (-1 when killed).
  int Stop(std::chrono::milliseconds timeout = std::chrono::milliseconds(5000));
  bool running() const;
  std::string Log() const;
  const std::string& log_path() const { return log_path_; }

 private:
  pid_t pid_ = -1;
  int stdin_fd_ = -1;
  std::string log_path_;
  mutable int exit_status_ = 0;
  mutable bool exited_ = false;
};

/// A TCP port on 127.0.0.1 that was free a moment ago.
int FreeTcpPort();

}  // namespace ioct::tools
