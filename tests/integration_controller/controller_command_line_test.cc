// ioct-controller's start-up refusals for the safety I/O (issue 14, "Safety I/O fails closed"): without
// the safety I/O module (--modbus) the process must not run unless --simulated-safety-io says so, and that
// flag is refused on a real bus. Each case runs the binary and checks its exit status and message; none
// needs a simulator, since the refusals come before any bus is opened.

#include <doctest/doctest.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "ioct/tools/child_process.h"

namespace {

using ioct::tools::ChildProcess;
using std::chrono::milliseconds;

const std::string kBin = std::string(IOCT_BINARY_DIR) + "/bin/";

// A folder with a valid configuration and key, so that only the flags under test can be refused.
struct Folder {
  std::string dir;
  Folder() {
    static int counter = 0;
    dir = std::string(IOCT_BINARY_DIR) + "/tests/controller_command_line_" + std::to_string(::getpid()) +
          "_" + std::to_string(++counter);
    REQUIRE(std::system(("mkdir -p " + dir).c_str()) == 0);
    std::ofstream(dir + "/approval.key") << std::string(64, 'a') << "\n";
    std::ofstream(dir + "/controller.json") << nlohmann::json{{"approval_key_file", "approval.key"}}.dump();
  }
};

// Runs ioct-controller with `flags` after --config and --listen; returns its exit status (-1: it was still
// running after `timeout` and had to be killed) and its output.
int RunController(const Folder& folder, const std::vector<std::string>& flags, std::string* output,
                  milliseconds timeout = milliseconds(15000)) {
  std::vector<std::string> arguments = {"--config", folder.dir + "/controller.json", "--listen",
                                        "tcp:127.0.0.1:0"};
  arguments.insert(arguments.end(), flags.begin(), flags.end());
  ChildProcess controller(kBin + "ioct-controller", arguments, folder.dir + "/controller.log");
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (controller.running() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(milliseconds(20));
  const bool exited = !controller.running();
  const int status = controller.Stop();
  *output = controller.Log();
  return exited ? status : -1;
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

}  // namespace

TEST_CASE("ioct-controller refuses to start without --modbus unless --simulated-safety-io is given") {
  const Folder folder;
  std::string output;
  const int status = RunController(folder, {"--can", "udp_multicast:239.74.163.250:41999"}, &output);
  CHECK_MESSAGE(status == 2, output);
  // The message names the missing flag, what it accepts, and the explicit way to run without it.
  CHECK_MESSAGE(Contains(output, "--modbus"), output);
  CHECK_MESSAGE(Contains(output, "tcp:HOST:PORT"), output);
  CHECK_MESSAGE(Contains(output, "--simulated-safety-io"), output);
  CHECK_MESSAGE(Contains(output, "not monitored"), output);
  CHECK_FALSE_MESSAGE(Contains(output, "drives configured"), output);  // refused before touching the bus
}

TEST_CASE("ioct-controller refuses --simulated-safety-io on a real bus (socketcan)") {
  const Folder folder;
  std::string output;
  const int status = RunController(folder, {"--can", "socketcan:vcan0", "--simulated-safety-io"}, &output);
  CHECK_MESSAGE(status == 2, output);
  CHECK_MESSAGE(Contains(output, "--simulated-safety-io is refused on socketcan:vcan0"), output);
  CHECK_MESSAGE(Contains(output, "--modbus"), output);
}

TEST_CASE("ioct-controller refuses --simulated-safety-io together with --modbus") {
  const Folder folder;
  std::string output;
  const int status = RunController(folder,
                                   {"--can", "udp_multicast:239.74.163.250:41999", "--modbus",
                                    "tcp:127.0.0.1:1502", "--simulated-safety-io"},
                                   &output);
  CHECK_MESSAGE(status == 2, output);
  CHECK_MESSAGE(Contains(output, "--modbus and --simulated-safety-io exclude each other"), output);
}
