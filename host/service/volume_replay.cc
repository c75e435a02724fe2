#include "ioct/host/service/volume_replay.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <system_error>

namespace ioct::host::service {
namespace {

constexpr const char* kAcceptedExtensions = ".nrrd, .nhdr, .npz, .vol";

bool IsVolumeFile(const std::filesystem::path& path) {
  VolumeFormat format;
  return VolumeFormatFromPath(path.string(), &format);
}

}  // namespace

void VolumeReplayOptions::Validate() const {
  if (path.empty())
    throw std::invalid_argument("VolumeReplayOptions: path is empty; expected a file or directory");
  if (!std::isfinite(rate_hz) || rate_hz <= 0.0 || rate_hz > 1000.0) {
    std::ostringstream out;
    out << "VolumeReplayOptions: rate_hz = " << rate_hz << "; expected (0, 1000]";
    throw std::invalid_argument(out.str());
  }
  read.Validate();
}

VolumeReplay::VolumeReplay(const VolumeReplayOptions& options, std::function<void(const std::string&)> log)
    : options_(options), log_(std::move(log)) {
  options_.Validate();
  namespace fs = std::filesystem;
  std::error_code error;
  const fs::file_status status = fs::status(options_.path, error);
  if (error || !fs::exists(status))
    throw std::invalid_argument("replay " + options_.path + ": does not exist" +
                                (error ? " (" + error.message() + ")" : std::string()));
  if (fs::is_directory(status)) {
    for (const fs::directory_entry& entry : fs::directory_iterator(options_.path, error)) {
      if (entry.is_regular_file() && IsVolumeFile(entry.path())) files_.push_back(entry.path().string());
    }
    if (error) throw std::invalid_argument("replay " + options_.path + ": cannot list: " + error.message());
    std::sort(files_.begin(), files_.end());
    if (files_.empty())
      throw std::invalid_argument("replay " + options_.path +
                                  ": directory holds no volume files; accepted: " + kAcceptedExtensions);
  } else if (fs::is_regular_file(status)) {
    if (!IsVolumeFile(options_.path))
      throw std::invalid_argument("replay " + options_.path +
                                  ": not a volume file; accepted: " + kAcceptedExtensions);
    files_.push_back(options_.path);
  } else {
    throw std::invalid_argument("replay " + options_.path + ": neither a regular file nor a directory");
  }
}

void VolumeReplay::RequestStop() {
  {
    const std::lock_guard<std::mutex> lock(stop_mutex_);
    stop_requested_ = true;
  }
  stop_signal_.notify_all();
}

bool VolumeReplay::WaitUntil(std::chrono::steady_clock::time_point due) {
  std::unique_lock<std::mutex> lock(stop_mutex_);
  return !stop_signal_.wait_until(lock, due, [this] { return stop_requested_; });
}

bool VolumeReplay::Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* /*projection*/,
                           std::string* why) {
  using Clock = std::chrono::steady_clock;
  const auto period =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / options_.rate_hz));
  while (true) {
    if (finished_) {
      *why = finished_why_;
      return false;
    }
    if (!started_) {
      next_due_ = Clock::now();
      started_ = true;
    }
    if (!WaitUntil(next_due_)) {
      *why = "replay stopped";
      return false;
    }
    const std::string& file = files_[next_file_];
    ioct::host::VolumeFileInfo info;
    const FileStatus status = ReadVolumeFile(file, options_.read, volume, &info);
    next_file_ = (next_file_ + 1) % files_.size();
    const bool pass_ends = next_file_ == 0;
    if (status.ok()) {
      ++read_in_pass_;
      last_.volume_id += 1;
      last_.file = file;
      last_.pass = pass_;
      last_.has_acquisition_time = false;
      last_.served = Clock::now();
      // The next one is due a period after this one was; a replay that fell behind does not burst.
      next_due_ = std::max(next_due_ + period, Clock::now());
    } else {
      skipped_.push_back({file, status.message()});
      if (log_) log_("replay: skipped an unreadable file: " + skipped_.back().Describe());
    }
    if (pass_ends) {
      if (read_in_pass_ == 0) {
        finished_ = true;
        finished_why_ = "replay finished: none of the " + std::to_string(files_.size()) + " files in " +
                        options_.path + " could be read";
      } else if (options_.once) {
        finished_ = true;
        finished_why_ = "replay finished: " + std::to_string(read_in_pass_) + " of " +
                        std::to_string(files_.size()) + " files played once";
      }
      ++pass_;
      read_in_pass_ = 0;
    }
    if (status.ok()) return true;
  }
}

}  // namespace ioct::host::service
