#include "ioct/tools/child_process.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace ioct::tools {

ChildProcess::ChildProcess(const std::string& program, const std::vector<std::string>& arguments,
                           const std::string& log_path)
    : log_path_(log_path) {
  if (::access(program.c_str(), X_OK) != 0) {
    throw std::runtime_error("ChildProcess: " + program + " is not an executable (build it first)");
  }
  int pipe_fds[2];
  if (::pipe(pipe_fds) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  const int log_fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (log_fd < 0) throw std::runtime_error("cannot create " + log_path);
  std::vector<std::string> storage = arguments;
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(program.c_str()));
  for (std::string& argument : storage) argv.push_back(argument.data());
  argv.push_back(nullptr);
  // vfork, not fork: fork write-protects every page of this process (the demo holds ~1 GB of volumes)
  // for copy-on-write, and each first write to a page afterwards is a page fault (~10 us in a VM): the
  // first pose after a microscope started took 90-160 ms instead of 20 ms. The child shares our memory
  // until execv and makes only system calls (prctl, dup2, close, execv, _exit) on values prepared above.
  pid_ = ::vfork();
  if (pid_ < 0) throw std::runtime_error(std::string("vfork: ") + std::strerror(errno));
  if (pid_ == 0) {
    // Ends with us, also when we are killed (Ctrl-C on ioct-demo): no simulator or controller is left.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    ::dup2(pipe_fds[0], STDIN_FILENO);
    ::dup2(log_fd, STDOUT_FILENO);
    ::dup2(log_fd, STDERR_FILENO);
    ::close(pipe_fds[0]);
    ::close(pipe_fds[1]);
    ::close(log_fd);
    ::execv(program.c_str(), argv.data());
    ::_exit(127);
  }
  ::close(pipe_fds[0]);
  ::close(log_fd);
  stdin_fd_ = pipe_fds[1];
}

ChildProcess::~ChildProcess() {
  if (running()) (void)Stop();
  if (stdin_fd_ >= 0) ::close(stdin_fd_);
}

void ChildProcess::Send(const std::string& line) {
  const std::string text = line + "\n";
  if (::write(stdin_fd_, text.data(), text.size()) != static_cast<ssize_t>(text.size())) {
    throw std::runtime_error("ChildProcess::Send: write to the child's stdin failed");
  }
}

bool ChildProcess::running() const {
  if (pid_ <= 0 || exited_) return false;
  int status = 0;
  const pid_t result = ::waitpid(pid_, &status, WNOHANG);
  if (result == pid_) {
    exited_ = true;
    exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return false;
  }
  return true;
}

std::string ChildProcess::Log() const {
  std::ifstream in(log_path_);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::size_t ChildProcess::log_size() const {
  std::error_code error;
  const auto size = std::filesystem::file_size(log_path_, error);
  return error ? 0 : static_cast<std::size_t>(size);
}

bool ChildProcess::WaitForLog(const std::string& text, std::chrono::milliseconds timeout,
                              std::size_t from) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (Log().find(text, from) != std::string::npos) return true;
    if (!running()) return Log().find(text, from) != std::string::npos;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

int ChildProcess::Stop(std::chrono::milliseconds timeout) {
  if (!running()) return exit_status_;
  ::kill(pid_, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (!running()) return exit_status_;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ::kill(pid_, SIGKILL);
  int status = 0;
  ::waitpid(pid_, &status, 0);
  exited_ = true;
  exit_status_ = -1;
  return -1;
}

int FreeTcpPort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  socklen_t length = sizeof address;
  if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
    throw std::runtime_error("FreeTcpPort: cannot bind a socket on 127.0.0.1");
  }
  const int port = ntohs(address.sin_port);
  ::close(fd);
  return port;
}

}  // namespace ioct::tools
