#include "ioct/host/service/igtl_server.h"

#include <doctest/doctest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include "igtl_test_client.h"

namespace ioct::host::service::igtl {
namespace {

using namespace std::chrono_literals;
using testing::TestClient;

struct Lines {
  std::mutex mutex;
  std::vector<std::string> lines;
  void operator()(const std::string& line) {
    const std::lock_guard<std::mutex> lock(mutex);
    lines.push_back(line);
  }
  bool Has(const std::string& part) {
    const std::lock_guard<std::mutex> lock(mutex);
    for (const auto& line : lines)
      if (line.find(part) != std::string::npos) return true;
    return false;
  }
};

IgtlServerOptions LocalOptions() {
  IgtlServerOptions options;
  options.endpoint = "tcp:127.0.0.1:0";
  return options;
}

std::shared_ptr<const OutgoingMessage> Text(const std::string& device, const std::string& text) {
  return MakeMessage("STRING", device, 0, PackString(text));
}

std::string TextOf(const testing::Message& message) {
  std::string text, why;
  REQUIRE(UnpackString(message.body, &text, &why));
  return text;
}

// Raw bytes of a message whose header claims `crc` (not the body's).
std::vector<std::uint8_t> WithCrc(const OutgoingMessage& message, std::uint64_t crc) {
  std::vector<std::uint8_t> bytes(message.head);
  Header header = UnpackHeader(std::span<const std::uint8_t, kHeaderBytes>(bytes.data(), kHeaderBytes));
  header.crc = crc;
  const auto packed = PackHeader(header);
  std::copy(packed.begin(), packed.end(), bytes.begin());
  return bytes;
}

bool WaitFor(const std::function<bool()>& condition, std::chrono::milliseconds timeout = 3000ms) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!condition()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

TEST_CASE("IgtlServer sends a new client the latest message of each kind at once, then every update") {
  Lines log;
  IgtlServer server(LocalOptions(), std::ref(log), {});
  server.Publish(Text("WorkflowState", "acquire"));
  server.Publish(Text("WorkflowState", "wait_for_target"));  // replaces the first
  server.Publish(Text("ServiceFault", "REPLAY_FILE_UNREADABLE: x"));
  TestClient client(server.endpoint());
  auto first = client.Receive();
  REQUIRE(first);
  CHECK(first->header.device_name == "WorkflowState");
  CHECK(TextOf(*first) == "wait_for_target");
  auto second = client.Receive();
  REQUIRE(second);
  CHECK(second->header.device_name == "ServiceFault");
  CHECK(WaitFor([&] { return server.client_count() == 1; }));
  server.Publish(Text("WorkflowState", "aborted"));
  auto update = client.Receive();
  REQUIRE(update);
  CHECK(TextOf(*update) == "aborted");
  CHECK_FALSE(client.Receive(200ms));  // nothing more, nothing doubled
  CHECK(log.Has("igtl: client 1 connected"));
}

TEST_CASE("IgtlServer hands out a received message with its version 2 extended header and metadata removed") {
  IgtlServer server(LocalOptions(), {}, {});
  TestClient client(server.endpoint());
  std::vector<std::uint8_t> body{0, 12, 0, 4, 0, 0, 0, 3, 0, 0, 0, 1};
  const auto content = PackString("abort");
  body.insert(body.end(), content.begin(), content.end());
  body.insert(body.end(), 7, 0x55);
  Header header;
  header.version = 2;
  header.type = "STRING";
  header.device_name = "Command";
  header.body_bytes = body.size();
  header.crc = Crc64(body);
  const auto packed = PackHeader(header);
  std::vector<std::uint8_t> bytes(packed.begin(), packed.end());
  bytes.insert(bytes.end(), body.begin(), body.end());
  client.Send(bytes);
  std::vector<Received> received;
  REQUIRE(WaitFor([&] {
    server.TakeReceived(&received);
    return !received.empty();
  }));
  CHECK(received[0].header.version == 2);
  CHECK(received[0].header.device_name == "Command");
  CHECK(received[0].content == content);
}

TEST_CASE("IgtlServer closes a client that sends a bad CRC or an oversize body, and the others go on") {
  Lines log;
  IgtlServerOptions options = LocalOptions();
  options.max_receive_body_bytes = 1024;
  IgtlServer server(options, std::ref(log), {});
  TestClient good(server.endpoint());
  TestClient bad_crc(server.endpoint());
  TestClient oversize(server.endpoint());
  REQUIRE(WaitFor([&] { return server.client_count() == 3; }));
  const auto message = MakeMessage("STRING", "Command", 0, PackString("abort"));
  const std::uint64_t crc =
      UnpackHeader(std::span<const std::uint8_t, kHeaderBytes>(message->head.data(), kHeaderBytes)).crc;
  bad_crc.Send(WithCrc(*message, crc ^ 1));
  CHECK(bad_crc.ClosedWithin(3000ms));
  const auto big = MakeMessage("STRING", "Command", 0, PackString(std::string(2000, 'x')));
  oversize.Send(*big);
  CHECK(oversize.ClosedWithin(3000ms));
  CHECK(log.Has("dropped: bad CRC: STRING Command"));
  CHECK(log.Has("dropped: oversize body: STRING Command of 2004 bytes; accepted: at most 1024"));
  CHECK(WaitFor([&] { return server.clients_dropped() == 2; }));
  good.Send(*message);
  std::vector<Received> received;
  CHECK(WaitFor([&] {
    server.TakeReceived(&received);
    return received.size() == 1;
  }));
  server.Publish(Text("WorkflowState", "idle"));
  CHECK(good.ReceiveFrom("STRING", "WorkflowState"));
}

TEST_CASE("IgtlServer drops a client that does not read, without blocking the publisher or the others") {
  Lines log;
  IgtlServerOptions options = LocalOptions();
  options.max_queued_bytes = 1u << 20;
  options.stall_timeout = 500ms;
  IgtlServer server(options, std::ref(log), {});
  TestClient stalled(server.endpoint());  // never reads
  TestClient reader(server.endpoint());
  REQUIRE(WaitFor([&] { return server.client_count() == 2; }));
  auto voxels = std::make_shared<std::vector<std::uint8_t>>(256 * 1024, 7);
  std::atomic<bool> stop{false};
  std::atomic<int> read_count{0};
  std::thread reading([&] {
    while (!stop)
      if (reader.Receive(100ms)) ++read_count;
  });
  // Messages that are not coalesced (not IMAGE) fill the stalled client's queue past its bound.
  double slowest_publish_ms = 0.0;
  // 256 KiB every 5 ms (51 MB/s): the reader keeps up even under a sanitizer, the stalled client's kernel
  // buffers fill within a second.
  for (int n = 0; n < 800 && server.clients_dropped() == 0; ++n) {
    const auto message = MakeMessage("NDARRAY", "Data", 0, {}, *voxels, voxels);
    const auto start = std::chrono::steady_clock::now();
    server.Publish(message);
    slowest_publish_ms =
        std::max(slowest_publish_ms,
                 std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    std::this_thread::sleep_for(5ms);
  }
  CHECK(WaitFor([&] { return server.clients_dropped() == 1; }));
  CHECK(log.Has("dropped: not reading fast enough"));
  CHECK(log.Has("(igtl.send_queue_mib)"));
  CHECK(slowest_publish_ms < 50.0);  // a queue append, not a send
  const int read_before = read_count;
  server.Publish(MakeMessage("NDARRAY", "Data", 0, {}, *voxels, voxels));
  CHECK(WaitFor([&] { return read_count > read_before; }));
  stop = true;
  reading.join();
  CHECK(server.client_count() == 1);

  // IMAGEs are coalesced, so a client that stops reading is dropped for stalling instead.
  TestClient stalled_on_images(server.endpoint());
  REQUIRE(WaitFor([&] { return server.client_count() == 2; }));
  for (int n = 0; n < 100 && server.clients_dropped() == 1; ++n) {
    server.Publish(MakeMessage("IMAGE", "Volume", 0, {}, *voxels, voxels));
    std::this_thread::sleep_for(10ms);
  }
  CHECK(WaitFor([&] { return server.clients_dropped() == 2; }));
  CHECK(log.Has("dropped: stalled: took no byte for 500 ms"));
  CHECK(server.images_coalesced() > 0);
}

TEST_CASE("IgtlServer gives a slow reader the newest IMAGE rather than a backlog, after the older poses") {
  IgtlServer server(LocalOptions(), {}, {});
  TestClient client(server.endpoint());
  REQUIRE(WaitFor([&] { return server.client_count() == 1; }));
  auto voxels = std::make_shared<std::vector<std::uint8_t>>(8u << 20, 1);  // 8 MiB: more than a socket holds
  for (std::uint64_t n = 1; n <= 5; ++n) {
    server.Publish(MakeMessage("IMAGE", "Volume", n, {}, *voxels, voxels));
    server.Publish(
        MakeMessage("TRANSFORM", "NeedleTipToVolume", n, PackTransform(Eigen::Matrix4d::Identity())));
  }
  std::vector<std::uint64_t> images, transforms;
  while (auto message = client.Receive(500ms)) {
    (message->header.type == "IMAGE" ? images : transforms).push_back(message->header.timestamp);
    if (!transforms.empty() && transforms.back() == 5 && !images.empty() && images.back() == 5) break;
  }
  CHECK(transforms == std::vector<std::uint64_t>{1, 2, 3, 4, 5});  // every pose
  REQUIRE_FALSE(images.empty());
  CHECK(images.back() == 5);  // the newest volume
  CHECK(images.size() < 5);   // not every one: coalesced while the first was being sent
  CHECK(server.images_coalesced() == 5 - images.size());
}

TEST_CASE("IgtlServer refuses a client beyond max_clients and validates its options") {
  Lines log;
  IgtlServerOptions options = LocalOptions();
  options.max_clients = 1;
  IgtlServer server(options, std::ref(log), {});
  TestClient first(server.endpoint());
  REQUIRE(WaitFor([&] { return server.client_count() == 1; }));
  TestClient second(server.endpoint());
  CHECK(second.ClosedWithin(3000ms));
  CHECK(log.Has("refused"));
  IgtlServerOptions bad = LocalOptions();
  bad.endpoint = "unix:/tmp/x";
  CHECK_THROWS_WITH_AS(bad.Validate(), doctest::Contains("accepted: \"tcp:HOST:PORT\""),
                       std::invalid_argument);
  bad = LocalOptions();
  bad.max_clients = 0;
  CHECK_THROWS_WITH_AS(bad.Validate(), doctest::Contains("max_clients = 0; accepted: [1, 64]"),
                       std::invalid_argument);
}

}  // namespace
}  // namespace ioct::host::service::igtl
