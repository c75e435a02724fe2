#include "ioct/hal/socketcan_bus.h"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "ioct/proto/check.h"

namespace ioct::hal {
namespace {

[[noreturn]] void ThrowErrno(const std::string& what) {
  throw std::runtime_error("SocketCanBus: " + what + ": " + std::strerror(errno));
}

}  // namespace

bool SocketCanAvailable(std::string* reason) {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    if (reason != nullptr) {
      *reason = std::string("socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: ") + std::strerror(errno) +
                " (kernel without CAN support, or module can_raw not loaded)";
    }
    return false;
  }
  ::close(fd);
  return true;
}

SocketCanBus::SocketCanBus(const std::string& interface, const CanBusOptions& options)
    : name_("socketcan:" + interface) {
  options.Validate();
  if (interface.empty() || interface.size() >= IFNAMSIZ) {
    throw std::invalid_argument("SocketCanBus: interface name '" + interface +
                                "' must have 1..15 characters");
  }
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC | SOCK_NONBLOCK, CAN_RAW);
  if (fd_ < 0) ThrowErrno("socket(PF_CAN) (no SocketCAN in this kernel?)");
  try {
    ifreq request{};
    std::strncpy(request.ifr_name, interface.c_str(), IFNAMSIZ - 1);
    if (::ioctl(fd_, SIOCGIFINDEX, &request) != 0) ThrowErrno("no CAN interface '" + interface + "'");
    if (options.receive_error_frames) {
      const can_err_mask_t mask = CAN_ERR_MASK;
      if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof(mask)) != 0) {
        ThrowErrno("CAN_RAW_ERR_FILTER");
      }
    }
    const int own = options.receive_own_messages ? 1 : 0;
    if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof(own)) != 0) {
      ThrowErrno("CAN_RAW_RECV_OWN_MSGS");
    }
    sockaddr_can address{};
    address.can_family = AF_CAN;
    address.can_ifindex = request.ifr_ifindex;
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
      ThrowErrno("bind " + interface);
    }
  } catch (...) {
    ::close(fd_);
    throw;
  }
}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0) ::close(fd_);
}

HalStatus SocketCanBus::Send(const CanFrame& frame) {
  IOCT_CHECK(frame.Valid(), "SocketCanBus::Send: invalid frame id " + std::to_string(frame.id));
  if (frame.error) return HalStatus(HalCode::kUnsupported, "error frames cannot be sent on SocketCAN");
  can_frame raw{};
  raw.can_id = frame.id | (frame.extended ? CAN_EFF_FLAG : 0u) | (frame.remote ? CAN_RTR_FLAG : 0u);
  raw.can_dlc = frame.dlc;
  std::memcpy(raw.data, frame.data.data(), frame.dlc);
  const ssize_t written = ::write(fd_, &raw, sizeof(raw));
  if (written == static_cast<ssize_t>(sizeof(raw))) return HalStatus::Ok();
  if (errno == EAGAIN || errno == ENOBUFS) {
    return HalStatus::Format(HalCode::kWouldBlock, "%s transmit queue full", name_.c_str());
  }
  if (errno == ENETDOWN) {
    state_ = CanBusState::kBusOff;
    return HalStatus::Format(HalCode::kBusOff, "%s is down (bus-off or link down)", name_.c_str());
  }
  return HalStatus::Format(HalCode::kIo, "write %s: %s", name_.c_str(), std::strerror(errno));
}

HalStatus SocketCanBus::Receive(CanFrame& frame, std::chrono::microseconds timeout) {
  using std::chrono::steady_clock;
  const auto deadline = steady_clock::now() + timeout;
  while (true) {
    can_frame raw{};
    const ssize_t size = ::read(fd_, &raw, sizeof(raw));
    if (size == static_cast<ssize_t>(sizeof(raw))) {
      CanFrame decoded;
      decoded.timestamp = steady_clock::now();
      decoded.error = (raw.can_id & CAN_ERR_FLAG) != 0;
      decoded.extended = (raw.can_id & CAN_EFF_FLAG) != 0;
      decoded.remote = (raw.can_id & CAN_RTR_FLAG) != 0;
      decoded.id = raw.can_id & (decoded.error      ? CAN_ERR_MASK
                                 : decoded.extended ? CAN_EFF_MASK
                                                    : CAN_SFF_MASK);
      decoded.dlc = raw.can_dlc > 8 ? 8 : raw.can_dlc;
      std::memcpy(decoded.data.data(), raw.data, decoded.dlc);
      if (decoded.error) state_ = BusStateAfterErrorFrame(decoded, state_);
      frame = decoded;
      return HalStatus::Ok();
    }
    if (size >= 0) return HalStatus::Format(HalCode::kMalformed, "short read of %zd bytes", size);
    if (errno != EAGAIN && errno != EINTR) {
      return HalStatus::Format(HalCode::kIo, "read %s: %s", name_.c_str(), std::strerror(errno));
    }
    const auto remaining = deadline - steady_clock::now();
    if (remaining <= steady_clock::duration::zero())
      return HalStatus(HalCode::kTimeout, "no frame within the timeout");
    const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(remaining).count();
    timespec wait{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
    pollfd descriptor{fd_, POLLIN, 0};
    if (::ppoll(&descriptor, 1, &wait, nullptr) < 0 && errno != EINTR) {
      return HalStatus::Format(HalCode::kIo, "ppoll %s: %s", name_.c_str(), std::strerror(errno));
    }
  }
}

HalStatus SocketCanBus::SetFilters(std::span<const CanFilter> filters) {
  std::vector<can_filter> raw;
  for (const CanFilter& filter : filters) {
    can_filter f{};
    f.can_id = filter.id | (filter.extended ? CAN_EFF_FLAG : 0u);
    f.can_mask = filter.mask | (filter.match_extended ? CAN_EFF_FLAG : 0u);
    raw.push_back(f);
  }
  if (raw.empty()) raw.push_back(can_filter{0, 0});  // accept everything
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, raw.data(),
                   static_cast<socklen_t>(raw.size() * sizeof(can_filter))) != 0) {
    return HalStatus::Format(HalCode::kIo, "CAN_RAW_FILTER on %s: %s", name_.c_str(), std::strerror(errno));
  }
  return HalStatus::Ok();
}

}  // namespace ioct::hal
