#include "ioct/host/axial_projection.h"

#include <algorithm>
#include <string>
#include <thread>

#include "ioct/proto/check.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define IOCT_PROJECTION_X86 1
#endif

namespace ioct::host {
namespace {

std::uint64_t SumScalar(const std::uint8_t* p, int n) {
  std::uint64_t sum = 0;
  for (int k = 0; k < n; ++k) sum += p[k];
  return sum;
}

#if IOCT_PROJECTION_X86
// psadbw against zero sums 8 bytes into each 64-bit lane: 16 bytes per instruction, no overflow.
std::uint64_t SumSse2(const std::uint8_t* p, int n) {
  const __m128i zero = _mm_setzero_si128();
  __m128i a0 = zero, a1 = zero;
  int k = 0;
  for (; k + 32 <= n; k += 32) {
    a0 = _mm_add_epi64(a0, _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + k)), zero));
    a1 = _mm_add_epi64(a1, _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + k + 16)), zero));
  }
  const __m128i a = _mm_add_epi64(a0, a1);
  std::uint64_t lanes[2];
  _mm_storeu_si128(reinterpret_cast<__m128i*>(lanes), a);
  return lanes[0] + lanes[1] + SumScalar(p + k, n - k);
}

__attribute__((target("avx2"))) std::uint64_t SumAvx2(const std::uint8_t* p, int n) {
  const __m256i zero = _mm256_setzero_si256();
  __m256i a0 = zero, a1 = zero;
  int k = 0;
  for (; k + 64 <= n; k += 64) {
    a0 = _mm256_add_epi64(a0,
                          _mm256_sad_epu8(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + k)), zero));
    a1 = _mm256_add_epi64(
        a1, _mm256_sad_epu8(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + k + 32)), zero));
  }
  const __m256i a = _mm256_add_epi64(a0, a1);
  std::uint64_t lanes[4];
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(lanes), a);
  return lanes[0] + lanes[1] + lanes[2] + lanes[3] + SumSse2(p + k, n - k);
}

using SumFunction = std::uint64_t (*)(const std::uint8_t*, int);
SumFunction ChooseSum() { return __builtin_cpu_supports("avx2") ? SumAvx2 : SumSse2; }
#else
using SumFunction = std::uint64_t (*)(const std::uint8_t*, int);
SumFunction ChooseSum() { return SumScalar; }
#endif

const SumFunction kSumU8 = ChooseSum();

}  // namespace

void ProjectBScanU8(const std::uint8_t* samples, int ascan_count, int samples_per_ascan, float* row) {
  const float scale = 1.0f / static_cast<float>(samples_per_ascan);
  for (int i = 0; i < ascan_count; ++i) {
    const std::uint64_t sum =
        kSumU8(samples + static_cast<std::size_t>(i) * samples_per_ascan, samples_per_ascan);
    row[i] = static_cast<float>(sum) * scale;
  }
}

void ProjectBScanU16(const std::uint16_t* samples, int ascan_count, int samples_per_ascan, float* row) {
  const double scale = 1.0 / samples_per_ascan;
  for (int i = 0; i < ascan_count; ++i) {
    const std::uint16_t* a = samples + static_cast<std::size_t>(i) * samples_per_ascan;
    std::uint64_t sum = 0;
    // 32-bit partial sums vectorise; 65535 * 65536 fits, so flush every 65536 samples.
    for (int start = 0; start < samples_per_ascan; start += 65536) {
      const int end = std::min(samples_per_ascan, start + 65536);
      std::uint32_t partial = 0;
      for (int k = start; k < end; ++k) partial += a[k];
      sum += partial;
    }
    row[i] = static_cast<float>(static_cast<double>(sum) * scale);
  }
}

void AxialProjection::Reset(const VolumeGeometry& geometry) {
  geometry.Validate();
  geometry_ = geometry;
  image_.create(geometry.bscan_count, geometry.ascan_count, CV_32F);
  image_.setTo(0.0f);
  row_present_.assign(static_cast<std::size_t>(geometry.bscan_count), 0);
}

int AxialProjection::present_count() const {
  return static_cast<int>(std::count(row_present_.begin(), row_present_.end(), 1));
}

void AxialProjection::CheckBScan(int j, std::size_t samples) const {
  IOCT_CHECK(
      j >= 0 && j < geometry_.bscan_count && !image_.empty(),
      "AxialProjection::AddBScan: j = " + std::to_string(j) + " of " + std::to_string(geometry_.bscan_count));
  const std::size_t expected = static_cast<std::size_t>(geometry_.ascan_count) * geometry_.samples_per_ascan;
  IOCT_CHECK(samples == expected, "AxialProjection::AddBScan: " + std::to_string(samples) +
                                      " samples, expected " + std::to_string(expected));
}

void AxialProjection::AddBScan(int j, std::span<const std::uint8_t> bscan) {
  CheckBScan(j, bscan.size());
  ProjectBScanU8(bscan.data(), geometry_.ascan_count, geometry_.samples_per_ascan, image_.ptr<float>(j));
  row_present_[static_cast<std::size_t>(j)] = 1;
}

void AxialProjection::AddBScan(int j, std::span<const std::uint16_t> bscan) {
  CheckBScan(j, bscan.size());
  ProjectBScanU16(bscan.data(), geometry_.ascan_count, geometry_.samples_per_ascan, image_.ptr<float>(j));
  row_present_[static_cast<std::size_t>(j)] = 1;
}

void AxialProjection::Compute(const Volume& volume, int threads) {
  IOCT_CHECK(threads >= 1 && threads <= 64, "AxialProjection::Compute: threads = " + std::to_string(threads));
  const VolumeGeometry& g = volume.geometry();
  if (!(g == geometry_) || image_.empty()) Reset(g);
  const std::size_t per_bscan = static_cast<std::size_t>(g.ascan_count) * g.samples_per_ascan;
  const bool is_u8 = volume.sample_type() == SampleType::kUint8;
  auto work = [&](int j_begin, int j_end) {
    for (int j = j_begin; j < j_end; ++j) {
      float* row = image_.ptr<float>(j);
      if (!volume.bscan_present(j)) {
        std::fill(row, row + g.ascan_count, 0.0f);
        row_present_[static_cast<std::size_t>(j)] = 0;
        continue;
      }
      if (is_u8) {
        ProjectBScanU8(volume.u8().data() + per_bscan * j, g.ascan_count, g.samples_per_ascan, row);
      } else {
        ProjectBScanU16(volume.u16().data() + per_bscan * j, g.ascan_count, g.samples_per_ascan, row);
      }
      row_present_[static_cast<std::size_t>(j)] = 1;
    }
  };
  // Below ~16 MiB a second thread costs more to start than it saves.
  constexpr std::size_t kBytesPerThread = std::size_t{16} << 20;
  const int by_size =
      static_cast<int>(std::min<std::size_t>(64, 1 + volume.bytes().size() / kBytesPerThread));
  const int used = std::min({threads, g.bscan_count, by_size});
  if (used == 1) {
    work(0, g.bscan_count);
    return;
  }
  // One std::thread per extra worker; a pool would save ~20 us per call, small next to 2 ms of reading.
  std::thread workers[64];
  for (int t = 1; t < used; ++t) {
    workers[t] = std::thread(work, g.bscan_count * t / used, g.bscan_count * (t + 1) / used);
  }
  work(0, g.bscan_count / used);
  for (int t = 1; t < used; ++t) workers[t].join();
}

void AxialProjection::FilledForNetwork(double full_scale, cv::Mat* out) const {
  IOCT_CHECK(full_scale > 0.0,
             "AxialProjection::FilledForNetwork: full_scale = " + std::to_string(full_scale));
  out->create(image_.rows, image_.cols, CV_32F);
  const float scale = static_cast<float>(1.0 / full_scale);
  const int rows = image_.rows;
  const int cols = image_.cols;
  int previous = -1;
  for (int j = 0; j < rows; ++j) {
    if (!row_present_[static_cast<std::size_t>(j)]) continue;
    const float* in = image_.ptr<float>(j);
    float* o = out->ptr<float>(j);
    for (int i = 0; i < cols; ++i) o[i] = std::clamp(in[i] * scale, 0.0f, 1.0f);
    // Fill the lost rows between the previous present row and this one.
    const int gap_begin = previous + 1;
    for (int lost = gap_begin; lost < j; ++lost) {
      float* target = out->ptr<float>(lost);
      if (previous < 0) {
        std::copy(o, o + cols, target);
        continue;
      }
      const float w = static_cast<float>(lost - previous) / static_cast<float>(j - previous);
      const float* a = out->ptr<float>(previous);
      for (int i = 0; i < cols; ++i) target[i] = (1.0f - w) * a[i] + w * o[i];
    }
    previous = j;
  }
  if (previous < 0) {
    out->setTo(0.0f);
    return;
  }
  for (int lost = previous + 1; lost < rows; ++lost) {
    std::copy(out->ptr<float>(previous), out->ptr<float>(previous) + cols, out->ptr<float>(lost));
  }
}

}  // namespace ioct::host
