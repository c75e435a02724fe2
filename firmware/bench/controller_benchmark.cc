// Benchmarks of the controller's cyclic path (docs/controller.md keeps the results with machine and date).
// Inputs are prepared outside the timed loops. Run: build/bin/ioct-controller-benchmark

#include <benchmark/benchmark.h>

#include <memory>

#include "ioct/firmware/cyclic_loop.h"
#include "ioct/firmware/mock_joint_bus.h"
#include "ioct/firmware/motion_controller.h"
#include "ioct/firmware/plan_acceptance.h"
#include "ioct/firmware/profile_generator.h"
#include "ioct/hal/clock.h"

namespace {

using namespace ioct::firmware;

Segment LongSegment() {
  Segment segment;
  segment.phase = Phase::kApproach;
  segment.start_R_um = Vec3(0, 0, 0);
  segment.end_R_um = Vec3(100, 200, 1e6);
  segment.max_speed_um_per_s = 400;
  segment.max_accel_um_per_s2 = 4000;
  segment.contact_arc_length_um = 9e5;
  segment.contact_speed_um_per_s = 50;
  return segment;
}

// One tick of the whole controller on a mock bus while a plan runs (the worst regular path: profile,
// supervision, state publication every 10th tick).
void BM_MotionControllerTick(benchmark::State& state) {
  const ControllerConfig config = DefaultControllerConfig();
  auto channels = std::make_unique<ControllerChannels>();
  MockJointBus bus(3);
  MotionController controller(config, bus, *channels, SafetyIoSource::kSimulated);
  TimePoint now = TimePoint{} + std::chrono::seconds(1);
  for (int i = 0; i < 3; ++i) controller.Tick(now += config.period);
  auto command = std::make_unique<HostCommand>();
  command->kind = HostCommand::Kind::kStartPlan;
  command->plan.plan_id = 1;
  command->plan.segment_count = 1;
  command->plan.segments[0] = LongSegment();
  (void)channels->commands.TryPush(*command);
  StateSnapshot snapshot;
  for (auto _ : state) {
    controller.Tick(now += config.period);
    while (channels->states.TryPop(&snapshot)) {
    }
  }
  benchmark::DoNotOptimize(controller.setpoint_R_um());
}
BENCHMARK(BM_MotionControllerTick);

void BM_ProfileGeneratorAdvance(benchmark::State& state) {
  ProfileGenerator generator(std::chrono::microseconds(2000));
  generator.Start(LongSegment());
  for (auto _ : state) benchmark::DoNotOptimize(generator.Advance());
}
BENCHMARK(BM_ProfileGeneratorAdvance);

// Re-planning after a contact detection (the most expensive profile operation).
void BM_ArcProfilePlan(benchmark::State& state) {
  ArcProfile profile;
  const ArcLimits limits{.length_um = 1000,
                         .max_speed_um_per_s = 400,
                         .max_accel_um_per_s2 = 4000,
                         .contact_arc_um = 700,
                         .contact_speed_um_per_s = 50,
                         .contact_active = false};
  for (auto _ : state) {
    profile.Plan(100.0, 300.0, limits);
    benchmark::DoNotOptimize(profile.duration_s());
  }
}
BENCHMARK(BM_ArcProfilePlan);

void BM_SpscQueueHostCommand(benchmark::State& state) {
  auto queue = std::make_unique<SpscQueue<HostCommand, 16>>();
  HostCommand command;
  command.kind = HostCommand::Kind::kHeartbeat;
  for (auto _ : state) {
    (void)queue->TryPush(command);
    queue->Pop();
  }
}
BENCHMARK(BM_SpscQueueHostCommand);

// Plan acceptance of a 64-segment plan on the communication thread (token + limits).
void BM_PlanAcceptance64Segments(benchmark::State& state) {
  const ioct::proto::ApprovalKey key = ioct::proto::ApprovalKey::FromHex(std::string(64, 'b'));
  ioct::v1::Plan plan;
  for (int i = 0; i < 64; ++i) {
    ioct::v1::TrajectorySegment* s = plan.add_segments();
    s->set_sequence_number(static_cast<std::uint32_t>(i + 1));
    s->set_phase(ioct::v1::PHASE_FREE_SPACE);
    s->mutable_start_r_um()->set_x_um(10.0 * i);
    s->mutable_end_r_um()->set_x_um(10.0 * (i + 1));
    s->set_max_speed_um_per_s(500);
    s->set_max_accel_um_per_s2(5000);
    s->set_contact_arc_length_um(-1);
  }
  auto out = std::make_unique<PlanSegments>();
  std::uint64_t id = 0;
  for (auto _ : state) {
    state.PauseTiming();
    plan.set_plan_id(++id);
    ioct::proto::SignPlan(&plan, {1, 10'000'000'000}, key);
    PlanAcceptor acceptor(DefaultControllerConfig(), key, 1);
    state.ResumeTiming();
    benchmark::DoNotOptimize(acceptor.Accept(plan, TimePoint{std::chrono::seconds(1)}, out.get()));
  }
}
BENCHMARK(BM_PlanAcceptance64Segments);

// The real cyclic loop on the POSIX clock at 2 ms: reports wake-up latency and jitter percentiles.
void BM_CyclicLoopPosixClock(benchmark::State& state) {
  const ControllerConfig config = DefaultControllerConfig();
  auto channels = std::make_unique<ControllerChannels>();
  MockJointBus bus(3);
  MotionController controller(config, bus, *channels, SafetyIoSource::kSimulated);
  ioct::hal::PosixClock clock;
  CyclicLoop loop(clock, controller, config.period);
  for (auto _ : state) loop.RunTicks(50);
  const TimingSummary latency = Summarise(loop.statistics().wakeup_latency);
  const TimingSummary jitter = Summarise(loop.statistics().period_jitter);
  const TimingSummary compute = Summarise(loop.statistics().compute);
  state.counters["compute_p99_us"] = compute.p99_us;
  state.counters["wakeup_p50_us"] = latency.p50_us;
  state.counters["wakeup_p99_us"] = latency.p99_us;
  state.counters["jitter_p99_us"] = jitter.p99_us;
  state.counters["jitter_max_us"] = jitter.max_us;
}
BENCHMARK(BM_CyclicLoopPosixClock)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
