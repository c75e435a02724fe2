#pragma once
/// @file Recorded volumes served as if a microscope streamed them (ioct-hostd --replay, issue 13): one
/// volume file, or the volume files of a directory in name order (.nrrd/.nhdr, .npz, .vol, read by
/// volume_io.h), one every 1 / rate_hz seconds, in a loop or once. For researchers, for the 3D Slicer
/// bridge and for tests without a microscope.
///
/// A file that cannot be read is reported (with the reader's reason, through the log callback and
/// skipped()) and skipped; a pass in which no file could be read ends the replay, so that a directory of
/// broken files does not spin. Replayed files carry no acquisition time (NRRD, .npz and .vol hold none):
/// ReplayedVolume::has_acquisition_time is false, and no clock offset can be estimated from them.
///
/// Frames and units: the volumes' own (volume.h); rate in Hz; time on std::chrono::steady_clock.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <vector>

#include "ioct/host/service/devices.h"
#include "ioct/host/volume_io.h"

namespace ioct::host::service {

/// Options of VolumeReplay. Aggregate with defaults; Validate() throws std::invalid_argument.
struct VolumeReplayOptions {
  std::string path;        ///< a volume file, or a directory whose volume files are played in name order
  double rate_hz = 2.0;    ///< volumes per second, (0, 1000]
  bool once = false;       ///< true: each file once, then Acquire() fails with "replay finished"
  VolumeReadOptions read;  ///< spacing for .npz files (which carry none)
  void Validate() const;
};

/// What Acquire() served last.
struct ReplayedVolume {
  std::uint64_t volume_id = 0;                   ///< 1 for the first volume served, +1 per volume
  std::string file;                              ///< the file it was read from
  int pass = 0;                                  ///< 0 for the first pass through the files, +1 per loop
  bool has_acquisition_time = false;             ///< always false: the files carry no acquisition time
  std::chrono::steady_clock::time_point served;  ///< when Acquire() handed it out
};

/// A file skipped because it could not be read.
struct SkippedFile {
  std::string file;
  std::string reason;  ///< the reader's message
  /// "FILE: REASON", or the reason alone when it names the file already.
  std::string Describe() const { return reason.rfind(file, 0) == 0 ? reason : file + ": " + reason; }
};

/// The replay. Acquire() is called from one thread (the service's acquisition loop); RequestStop() may be
/// called from any thread (e.g. a signal handler thread) and makes a waiting Acquire() return at once.
class VolumeReplay : public MicroscopeSource {
 public:
  /// Lists the files. Throws std::invalid_argument naming the path when it does not exist, is neither a
  /// file nor a directory, is a file of another format, or is a directory without volume files (naming
  /// the accepted extensions). `log` (may be empty) receives one line per skipped file.
  explicit VolumeReplay(const VolumeReplayOptions& options, std::function<void(const std::string&)> log = {});

  /// Waits until the next volume is due (the first is due at once; then one per 1 / rate_hz, without
  /// drift), reads it and returns true. Unreadable files are skipped (logged, recorded in skipped()).
  /// False with `why` when the replay is finished (once), every file of a pass failed, or RequestStop()
  /// was called. `projection` is left as it is (the pose estimator computes it). Never throws.
  bool Acquire(ioct::host::Volume* volume, ioct::host::AxialProjection* projection,
               std::string* why) override;

  /// Makes Acquire() return false ("stopped") now and from then on. Thread-safe.
  void RequestStop();

  /// The files that will be played, in order.
  const std::vector<std::string>& files() const { return files_; }
  /// The volume Acquire() served last (volume_id 0 before the first).
  const ReplayedVolume& last() const { return last_; }
  /// Files skipped so far (each time it failed: in a loop a file may appear once per pass).
  const std::vector<SkippedFile>& skipped() const { return skipped_; }
  /// True once the replay ended (once, or no readable file): Acquire() will only fail from now on.
  bool finished() const { return finished_; }

 private:
  // Waits until `due` or a stop; false on a stop.
  bool WaitUntil(std::chrono::steady_clock::time_point due);

  VolumeReplayOptions options_;
  std::function<void(const std::string&)> log_;
  std::vector<std::string> files_;
  std::size_t next_file_ = 0;
  int pass_ = 0;
  int read_in_pass_ = 0;  // files read successfully in the current pass
  bool finished_ = false;
  std::string finished_why_;
  bool started_ = false;
  std::chrono::steady_clock::time_point next_due_{};
  ReplayedVolume last_;
  std::vector<SkippedFile> skipped_;
  std::mutex stop_mutex_;
  std::condition_variable stop_signal_;
  bool stop_requested_ = false;  // guarded by stop_mutex_
};

}  // namespace ioct::host::service
