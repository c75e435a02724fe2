#include "ioct/proto/frame_codec.h"

#include <doctest/doctest.h>
#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <google/protobuf/util/delimited_message_util.h>

#include <random>
#include <string>
#include <vector>

#include "ioct/v1/bscan.pb.h"
#include "ioct/v1/motion.pb.h"

namespace ioct::proto {
namespace {

ioct::v1::HostToController MakePlanMessage(int segments) {
  ioct::v1::HostToController message;
  auto* plan = message.mutable_plan();
  plan->set_plan_id(42);
  plan->set_approval_token("token");
  for (int n = 0; n < segments; ++n) {
    auto* s = plan->add_segments();
    s->set_sequence_number(static_cast<std::uint32_t>(n + 1));
    s->set_phase(ioct::v1::PHASE_FREE_SPACE);
    s->mutable_start_r_um()->set_x_um(n * 10.0);
    s->mutable_end_r_um()->set_x_um((n + 1) * 10.0);
    s->set_max_speed_um_per_s(500.0);
    s->set_max_accel_um_per_s2(2000.0);
    s->set_contact_arc_length_um(-1.0);
  }
  return message;
}

std::span<const std::uint8_t> Bytes(const std::string& s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

}  // namespace

TEST_CASE("EncodeFrame writes exactly protobuf's delimited format") {
  const auto message = MakePlanMessage(3);
  std::string ours;
  REQUIRE(EncodeFrame(message, kMaxMotionMessageBytes, &ours).ok());
  std::string theirs;
  {
    google::protobuf::io::StringOutputStream stream(&theirs);
    REQUIRE(google::protobuf::util::SerializeDelimitedToZeroCopyStream(message, &stream));
  }
  CHECK(ours == theirs);
}

TEST_CASE("FrameDecoder returns every frame when the stream is cut at every byte position") {
  std::string stream;
  std::vector<ioct::v1::HostToController> sent;
  for (int n = 0; n < 4; ++n) {
    sent.push_back(MakePlanMessage(n + 1));
    REQUIRE(EncodeFrame(sent.back(), kMaxMotionMessageBytes, &stream).ok());
  }
  for (std::size_t cut = 0; cut <= stream.size(); ++cut) {
    FrameDecoder decoder(kMaxMotionMessageBytes);
    std::vector<std::string> frames;
    std::string payload;
    auto drain = [&] {
      while (decoder.Next(&payload) == FrameDecoder::Step::kFrame) frames.push_back(payload);
    };
    decoder.Feed(Bytes(stream.substr(0, cut)));
    drain();
    decoder.Feed(Bytes(stream.substr(cut)));
    drain();
    REQUIRE(decoder.status().ok());
    REQUIRE(frames.size() == sent.size());
    for (std::size_t n = 0; n < sent.size(); ++n) {
      ioct::v1::HostToController parsed;
      REQUIRE(parsed.ParseFromString(frames[n]));
      CHECK(parsed.plan().segments_size() == sent[n].plan().segments_size());
    }
    CHECK(decoder.buffered_bytes() == 0);
  }
}

TEST_CASE("FrameDecoder fed one byte at a time reports a partial frame as buffered, never as a frame") {
  std::string stream;
  REQUIRE(EncodeFrame(MakePlanMessage(2), kMaxMotionMessageBytes, &stream).ok());
  FrameDecoder decoder(kMaxMotionMessageBytes);
  std::string payload;
  for (std::size_t n = 0; n + 1 < stream.size(); ++n) {
    decoder.Feed(Bytes(stream.substr(n, 1)));
    REQUIRE(decoder.Next(&payload) == FrameDecoder::Step::kNeedMore);
    CHECK_FALSE(decoder.HasFrame());
  }
  CHECK(decoder.buffered_bytes() == stream.size() - 1);
  decoder.Feed(Bytes(stream.substr(stream.size() - 1)));
  CHECK(decoder.HasFrame());
  CHECK(decoder.Next(&payload) == FrameDecoder::Step::kFrame);
}

TEST_CASE("FrameDecoder rejects an oversize prefix before the payload arrives") {
  // Announce 1 GiB: the decoder must fail on the 5-byte prefix alone, without waiting or allocating.
  std::string prefix;
  {
    google::protobuf::io::StringOutputStream stream(&prefix);
    google::protobuf::io::CodedOutputStream coded(&stream);
    coded.WriteVarint32(1u << 30);
  }
  FrameDecoder decoder(kMaxMotionMessageBytes);
  decoder.Feed(Bytes(prefix));
  std::string payload;
  REQUIRE(decoder.Next(&payload) == FrameDecoder::Step::kError);
  CHECK(decoder.status().code() == LinkCode::kOversize);
  CHECK(decoder.status().message().find("65536") != std::string::npos);
  CHECK(payload.capacity() < 1024);
  // Stays failed: nothing more is acted on.
  std::string good;
  REQUIRE(EncodeFrame(MakePlanMessage(1), kMaxMotionMessageBytes, &good).ok());
  decoder.Feed(Bytes(good));
  CHECK(decoder.Next(&payload) == FrameDecoder::Step::kError);
}

TEST_CASE("FrameDecoder rejects a size prefix longer than a varint32") {
  const std::string bad("\xff\xff\xff\xff\xff\x01", 6);
  FrameDecoder decoder(kMaxBScanMessageBytes);
  decoder.Feed(Bytes(bad));
  std::string payload;
  REQUIRE(decoder.Next(&payload) == FrameDecoder::Step::kError);
  CHECK(decoder.status().code() == LinkCode::kBadPrefix);
}

TEST_CASE("FrameDecoder rejects a 5-byte prefix above 2^32 - 1") {
  const std::string bad("\xff\xff\xff\xff\x7f", 5);
  FrameDecoder decoder(kMaxBScanMessageBytes);
  decoder.Feed(Bytes(bad));
  std::string payload;
  REQUIRE(decoder.Next(&payload) == FrameDecoder::Step::kError);
  CHECK(decoder.status().code() == LinkCode::kBadPrefix);
}

TEST_CASE("EncodeFrame refuses a message above the connection's limit") {
  ioct::v1::MicroscopeToHost message;
  message.mutable_bscan()->set_payload(std::string(kMaxMotionMessageBytes + 1, 'x'));
  std::string out;
  const LinkStatus status = EncodeFrame(message, kMaxMotionMessageBytes, &out);
  CHECK(status.code() == LinkCode::kOversize);
  CHECK(out.empty());
}

TEST_CASE("FrameDecoder survives random garbage without crashing and never yields an oversize frame") {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    std::string garbage(static_cast<std::size_t>(rng() % 300), '\0');
    for (char& c : garbage) c = static_cast<char>(rng());
    FrameDecoder decoder(128);
    decoder.Feed(Bytes(garbage));
    std::string payload;
    for (;;) {
      const auto step = decoder.Next(&payload);
      if (step != FrameDecoder::Step::kFrame) break;
      CHECK(payload.size() <= 128);
    }
  }
}

}  // namespace ioct::proto
