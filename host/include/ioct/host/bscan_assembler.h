#pragma once
/// @file Assembles volumes from the microscope's B-scan stream (proto/ioct/v1/bscan.proto): copies each
/// ioct.v1.BScan into its place in a Volume, updates the axial projection with it on arrival (so the
/// projection is ready with the last B-scan), knows which B-scans never arrived, and hands the volume
/// out when all B-scans of its volume_id are in, when a B-scan of a newer volume arrives, or on timeout.
///
/// Frames and units: the message's i/j/k and spacings are those of volume.h (spacings in um, optical
/// depth). Times are the host's std::chrono::steady_clock at arrival; acquisition_time_ns (the
/// microscope clock) is carried through, not compared with the host clock.

#include <chrono>
#include <cstdint>
#include <string>

#include "ioct/host/axial_projection.h"
#include "ioct/host/volume.h"
#include "ioct/v1/bscan.pb.h"

namespace ioct::host {

/// Options of BScanAssembler. Aggregate with defaults; Validate() throws std::invalid_argument naming
/// the field and the accepted range.
struct BScanAssemblerOptions {
  /// A volume is handed out incomplete this long after its first B-scan arrived. Accepted: 1 ms..60 s.
  std::chrono::milliseconds volume_timeout{200};
  int max_ascan_count = 8192;        ///< larger messages are rejected; accepted 1..65536
  int max_bscan_count = 4096;        ///< accepted 1..65536
  int max_samples_per_ascan = 8192;  ///< accepted 1..65536
  /// A B-scan whose volume (ascan_count x bscan_count x samples_per_ascan x sample bytes) would exceed
  /// this is rejected before anything is allocated; three volumes of this size may be held at once
  /// (filling, ready, taken). Accepted 1 .. 4 GiB.
  std::uint64_t max_volume_bytes = std::uint64_t{1} << 30;
  void Validate() const;
};

/// What happened to one B-scan handed to Add().
enum class AssemblerCode {
  kAccepted,
  kInvalid,    ///< the message is malformed (sizes, volume over max_volume_bytes, type, payload length,
               ///< geometry change within a volume)
  kDuplicate,  ///< this B-scan of the current volume was already in; ignored
  kStale,      ///< it belongs to an older volume than the one being filled; ignored
};

/// Stable text: "accepted", "invalid", "duplicate", "stale".
const char* AssemblerCodeName(AssemblerCode code);

/// Outcome of Add(): a code and, when not accepted, why.
struct [[nodiscard]] AssemblerStatus {
  AssemblerCode code = AssemblerCode::kAccepted;
  std::string message;
  bool ok() const { return code == AssemblerCode::kAccepted; }
};

/// Facts about a handed-out volume.
struct AssembledVolumeInfo {
  std::uint64_t volume_id = 0;
  bool complete = false;  ///< every B-scan arrived
  int present_count = 0;  ///< B-scans that arrived (the others are marked not present)
  int bscan_count = 0;
  std::int64_t first_acquisition_time_ns = 0;  ///< microscope clock of the first B-scan that arrived
  std::chrono::steady_clock::time_point first_arrival{};
  std::chrono::steady_clock::time_point handed_out{};  ///< when it became ready (complete or timeout)
};

/// Assembler with a filling and a ready buffer; TakeVolume swaps the ready one with the caller's, so three
/// buffers rotate and nothing is allocated after the first three volumes of a geometry. Not thread-safe:
/// call from one thread (the link's receive loop).
class BScanAssembler {
 public:
  using Clock = std::chrono::steady_clock;
  /// Throws std::invalid_argument on invalid options.
  explicit BScanAssembler(const BScanAssemblerOptions& options = {});

  /// Adds one B-scan that arrived at `now`. A B-scan of a newer volume_id first hands out the volume
  /// being filled (incomplete). Never throws.
  AssemblerStatus Add(const ioct::v1::BScan& bscan, Clock::time_point now);

  /// Hands out the volume being filled when its timeout has passed at `now`. Returns ready().
  bool Poll(Clock::time_point now);

  /// Whether a volume waits to be taken.
  bool ready() const { return ready_; }

  /// Moves the ready volume and its projection into `volume`/`projection` (their old buffers are kept
  /// for reuse) and fills `info`. Returns false (nothing changed) when none is ready.
  bool TakeVolume(Volume* volume, AxialProjection* projection, AssembledVolumeInfo* info);

  /// Forgets the volumes (the one being filled, the ready one) and their ids, as for a new microscope
  /// session whose volume ids start again, but keeps the buffers: a reconnecting microscope of the same
  /// geometry costs no allocation (each fresh 100 MB buffer costs ~25,000 page faults). Never throws.
  void Restart();

  /// Volumes handed out but replaced by a newer one before they were taken.
  std::uint64_t dropped_volumes() const { return dropped_volumes_; }
  /// Whether a volume is being filled, and its id.
  bool filling() const { return filling_; }
  std::uint64_t filling_volume_id() const { return filling_info_.volume_id; }

 private:
  struct Slot {
    Volume volume;
    AxialProjection projection;
  };
  void Start(const ioct::v1::BScan& bscan, const VolumeGeometry& geometry, SampleType type,
             Clock::time_point now);
  void HandOut(Clock::time_point now);

  BScanAssemblerOptions options_;
  Slot fill_slot_;
  Slot ready_slot_;
  bool filling_ = false;
  bool ready_ = false;
  bool any_volume_ = false;
  AssembledVolumeInfo filling_info_;
  AssembledVolumeInfo ready_info_;
  std::uint64_t dropped_volumes_ = 0;
};

}  // namespace ioct::host
