#include "ioct/drivers/cia402_sdo.h"

#include <doctest/doctest.h>

#include <cmath>
#include <stdexcept>

#include "ioct/drivers/canopen.h"
#include "simulated_network.h"

using namespace ioct;
using namespace ioct::drivers;
using namespace std::chrono_literals;

TEST_CASE("DrivePowerTo enables a simulated drive and disables it again") {
  testing::SimulatedNetwork network({1});
  SdoClient sdo(network.bus(), network, 1);
  REQUIRE(DrivePowerTo(sdo, network, PowerTarget::kEnabled, false, 1000ms).ok());
  CHECK(network.drive(0).power_state() == PowerState::kOperationEnabled);
  REQUIRE(DrivePowerTo(sdo, network, PowerTarget::kDisabled, false, 1000ms).ok());
  CHECK(network.drive(0).power_state() == PowerState::kSwitchOnDisabled);
}

TEST_CASE("DrivePowerTo refuses a faulted drive unless told to reset it") {
  testing::SimulatedNetwork network({1});
  SdoClient sdo(network.bus(), network, 1);
  network.drive(0).InjectFault(0x2310);
  network.Advance(20ms);
  CHECK(DrivePowerTo(sdo, network, PowerTarget::kEnabled, false, 500ms).code() == DriverCode::kFault);
  REQUIRE(DrivePowerTo(sdo, network, PowerTarget::kEnabled, true, 500ms).ok());
  CHECK(network.drive(0).power_state() == PowerState::kOperationEnabled);
}

TEST_CASE("ProfilePositionMove reaches the target with the new-set-point handshake") {
  testing::SimulatedNetwork network({2});
  SdoClient sdo(network.bus(), network, 2);
  REQUIRE(DrivePowerTo(sdo, network, PowerTarget::kEnabled, false, 1000ms).ok());
  JointScaling scaling;
  scaling.counts_per_um = 10.0;
  ProfileMoveOptions options;
  options.velocity_um_per_s = 2000;
  options.acceleration_um_per_s2 = 20000;
  double reached_um = 0;
  const hal::TimePoint start = network.Now();
  REQUIRE(ProfilePositionMove(sdo, network, scaling, 500.0, options, reached_um).ok());
  CHECK(std::abs(reached_um - 500.0) <= 2.0);  // the simulator's position window is 20 counts = 2 um
  const double took_s = std::chrono::duration<double>(network.Now() - start).count();
  CHECK(took_s >= 0.25);  // 500 um at 2000 um/s plus ramps
  CHECK(took_s < 1.0);
  CHECK(network.drive(0).mode() == 1);
}

TEST_CASE("ProfilePositionMove times out when the move cannot finish in time and refuses a disabled drive") {
  testing::SimulatedNetwork network({2});
  SdoClient sdo(network.bus(), network, 2);
  JointScaling scaling;
  ProfileMoveOptions options;
  double reached_um = 0;
  CHECK(ProfilePositionMove(sdo, network, scaling, 10.0, options, reached_um).code() == DriverCode::kState);
  REQUIRE(DrivePowerTo(sdo, network, PowerTarget::kEnabled, false, 1000ms).ok());
  options.velocity_um_per_s = 10;
  options.timeout = 100ms;
  CHECK(ProfilePositionMove(sdo, network, scaling, 1000.0, options, reached_um).code() ==
        DriverCode::kTimeout);
  CHECK(ProfilePositionMove(sdo, network, scaling, std::nan(""), options, reached_um).code() ==
        DriverCode::kInvalidArgument);
}
