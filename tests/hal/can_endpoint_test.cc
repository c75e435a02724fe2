#include "ioct/hal/can_endpoint.h"

#include <doctest/doctest.h>

#include <stdexcept>

using namespace ioct::hal;

TEST_CASE("ParseCanEndpoint reads socketcan interfaces") {
  const CanEndpoint endpoint = ParseCanEndpoint("socketcan:vcan0");
  CHECK(endpoint.kind == CanEndpoint::Kind::kSocketCan);
  CHECK(endpoint.interface == "vcan0");
  CHECK(endpoint.ToString() == "socketcan:vcan0");
}

TEST_CASE("ParseCanEndpoint reads IPv4 and IPv6 multicast groups with ports") {
  const CanEndpoint v4 = ParseCanEndpoint("udp_multicast:239.74.163.2:43113");
  CHECK(v4.kind == CanEndpoint::Kind::kUdpMulticast);
  CHECK(v4.group == "239.74.163.2");
  CHECK(v4.port == 43113);
  const CanEndpoint v6 = ParseCanEndpoint("udp_multicast:ff15:7079:7468:6f6e:6465:6d6f:6d63:6173:43200");
  CHECK(v6.group == "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173");
  CHECK(v6.port == 43200);
  const CanEndpoint bracketed = ParseCanEndpoint("udp_multicast:[ff15::1]:5000");
  CHECK(bracketed.group == "ff15::1");
  CHECK(bracketed.port == 5000);
  CHECK(ParseCanEndpoint(v6.ToString()).group == v6.group);
}

TEST_CASE("ParseCanEndpoint falls back to python-can's defaults") {
  const CanEndpoint bare = ParseCanEndpoint("udp_multicast");
  CHECK(bare.group == kUdpMulticastDefaultGroupIpv6);
  CHECK(bare.port == kUdpMulticastDefaultPort);
  const CanEndpoint group_only = ParseCanEndpoint("udp_multicast:239.74.163.2");
  CHECK(group_only.port == 43113);
}

TEST_CASE("ParseCanEndpoint rejects bad text with the accepted forms") {
  for (const char* text :
       {"", "can0", "socketcan:", "socketcan:averyveryverylongname", "udp_multicast:10.0.0.1:43113",
        "udp_multicast:239.74.163.2:0", "udp_multicast:239.74.163.2:70000", "udp_multicast:fe80::1:5",
        "udp_multicast:[ff15::1", "udp_multicast:notanaddress:1"}) {
    CAPTURE(text);
    CHECK_THROWS_AS(ParseCanEndpoint(text), std::invalid_argument);
  }
  try {
    (void)ParseCanEndpoint("udp_multicast:10.0.0.1:43113");
  } catch (const std::invalid_argument& error) {
    CHECK(std::string(error.what()).find("not a multicast group") != std::string::npos);
    CHECK(std::string(error.what()).find("accepted:") != std::string::npos);
  }
}

TEST_CASE("CanBusOptions rejects a hop limit outside 0..255") {
  CanBusOptions options;
  options.hop_limit = 256;
  CHECK_THROWS_AS(options.Validate(), std::invalid_argument);
}
