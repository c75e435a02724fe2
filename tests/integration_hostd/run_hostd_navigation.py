#!/usr/bin/python3
"""ioct-hostd in live mode as its own process, with the motion controller, the CiA 402 drive simulator, the
Modbus safety I/O simulator and the microscope simulator each as theirs, driven by an operator client
written from proto/ioct/v1/operator.proto (operator_client.py): start_navigation, a target picked from
what the service shows (the tip and the ILM it found), approve_plan for every plan shown, and the robot
reaches the target (the drive simulator's truth file, read only by this test); then the robot stops when a
navigation is aborted while it moves, when the operator's connection closes while it moves, and when
ioct-hostd gets SIGTERM while it moves (exit 0).
Usage: run_hostd_navigation.py BIN_DIR PROTOC PROTO_DIR WORK_DIR"""
import json
import math
import os
import random
import re
import shutil
import signal
import socket
import subprocess
import sys
import time

from operator_client import Link, PROTOCOL_VERSION, generate_python

SKIP = 77
START_R_UM = (2000.0, -3000.0, 1500.0)  # the joints at power-on
START_V_UM = (1250.0, 900.0, 880.0)     # where the tip is put in the volume (air, ~400 um above the ILM)
THETA_Z_RAD = 0.1                       # the needle's direction in the volume's XY plane
NEEDLE_DIRECTION_R = (0.0, math.cos(0.4), -math.sin(0.4))  # as the demo's needle: 0.4 rad pitch
MAX_ERROR_UM = 80.0  # a guard: the demo's air navigations (staged, fused) reach 8.7 +- 3.7 um
# After a stop the robot must stay put; the drive simulator redraws its unseen positioning error (about
# 5 +- 2 um in 3-D) once at rest, so a stopped robot may still jump that much. A motion that went on would
# cover 300-1000 um in that second.
MAX_DRIFT_UM = 15.0


def online_rotation_GR(theta_z):
    """host/src/registration.cc OnlineRotation_GR: columns x, y, z of R in G (= V in air)."""
    v_z = (0.0, 0.0, -1.0)
    v_y = (math.sin(theta_z), math.cos(theta_z), 0.0)
    v_x = (v_y[1] * v_z[2] - v_y[2] * v_z[1], v_y[2] * v_z[0] - v_y[0] * v_z[2], v_y[0] * v_z[1] - v_y[1] * v_z[0])
    return [[v_x[r], v_y[r], v_z[r]] for r in range(3)]


def apply(rotation, translation, p):
    return tuple(sum(rotation[r][c] * p[c] for c in range(3)) + translation[r] for r in range(3))


def read_truth(path):
    for _ in range(100):
        try:
            with open(path) as f:
                joints = {j["node_id"]: j["true_position_um"] for j in json.load(f)["joints"]}
            return tuple(joints[n] for n in (1, 2, 3))
        except (OSError, ValueError, KeyError):
            time.sleep(0.02)
    raise RuntimeError(f"cannot read the drive simulator's truth file {path}")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_log(path, pattern, timeout_s, process):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if os.path.exists(path) and re.search(pattern, open(path).read()):
            return True
        if process.poll() is not None:
            return False
        time.sleep(0.05)
    return False


class Operator:
    """One operator client of ioct-hostd: commands with their replies, and the latest state."""

    def __init__(self, operator_pb2, common_pb2, port, name, context):
        self.pb = operator_pb2
        self.context = context
        self.link = Link(socket.create_connection(("127.0.0.1", port), timeout=10))
        hello = self.link.receive(operator_pb2.HostToOperator, 10)
        if hello is None or not hello.HasField("hello"):
            raise RuntimeError(f"no Hello from ioct-hostd: {hello}")
        ours = operator_pb2.OperatorToHost()
        ours.hello.protocol_version = PROTOCOL_VERSION
        ours.hello.role = common_pb2.ROLE_OPERATOR
        ours.hello.name = name
        self.link.send(ours)
        self.next_id = 1
        self.latest = None

    def close(self):
        self.link.sock.close()

    def receive(self, timeout_s):
        message = self.link.receive(self.pb.HostToOperator, timeout_s)
        if message is not None and message.HasField("state"):
            self.latest = message.state
        return message

    def command(self, fill):
        request = self.pb.OperatorToHost()
        request.command.command_id = self.next_id
        self.next_id += 1
        fill(request.command)
        self.link.send(request)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            message = self.receive(5)
            if message is not None and message.HasField("reply") and \
                    message.reply.command_id == request.command.command_id:
                return message.reply
        raise RuntimeError(f"no reply to command {request.command.command_id}")

    def wait_state(self, predicate, timeout_s, what):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.latest is not None and predicate(self.latest):
                return self.latest
            self.receive(1)
        raise RuntimeError(f"timed out waiting for {what}; last state: {self.latest}" + self.context())

    def start_navigation(self, detail):
        """Starts a navigation and picks its target; returns the target (V, um)."""
        reply = self.command(lambda c: setattr(c.start_navigation, "detail", detail))
        print(f"start_navigation: {reply.message}")
        if not reply.ok:
            raise RuntimeError(f"start_navigation refused: {reply.message}")
        # The states before the start may still arrive (a client that just connected gets the last one):
        # this navigation's begin with idle (or later), never done or aborted at once.
        self.wait_state(lambda s: s.workflow_state not in ("done", "aborted"), 60, "the navigation's first state")
        state = self.wait_state(lambda s: (s.workflow_state == "wait_for_target" and s.pose.code == "ok") or
                                s.workflow_state == "aborted", 300, "a pose and wait_for_target")
        if state.workflow_state == "aborted":
            raise RuntimeError(f"the navigation ended before a target: {state.controller.message}")
        target = pick_target(state)

        def fill(c):
            c.select_target.target_V_um.x_um, c.select_target.target_V_um.y_um, \
                c.select_target.target_V_um.z_um = target
        reply = self.command(fill)
        print(f"select_target {[round(v, 1) for v in target]}: {reply.message}")
        if not reply.ok:
            raise RuntimeError(f"select_target refused: {reply.message}")
        return target

    def approve(self, plan_id):
        reply = self.command(lambda c: setattr(c.approve_plan, "plan_id", plan_id))
        print(f"approve_plan {plan_id}: {reply.message}")
        return reply


def pick_target(state):
    """The surgeon's target from what the service shows: 300 um further along the needle's line in XY,
    100 um deeper, and at least 150 um above the ILM the service found under that point."""
    pose = state.pose
    tip = (pose.tip_V_um.x_um, pose.tip_V_um.y_um, pose.tip_V_um.z_um)
    d = (pose.direction_V.x_um, pose.direction_V.y_um)
    norm = math.hypot(*d)
    target = [tip[0] + 300.0 * d[0] / norm, tip[1] + 300.0 * d[1] / norm, tip[2] + 100.0]
    layers = pose.layers
    column = round(((target[0] - layers.origin_V_um.x_um) * layers.direction_V.x_um +
                    (target[1] - layers.origin_V_um.y_um) * layers.direction_V.y_um) / layers.column_spacing_um)
    if 0 <= column < len(layers.ilm_depth_um) and math.isfinite(layers.ilm_depth_um[column]):
        target[2] = min(target[2], layers.ilm_depth_um[column] - 150.0)
    return target


def main():
    bin_dir, protoc, proto_dir, work = sys.argv[1:5]
    try:
        import google.protobuf  # noqa: F401  (Debian's python3-protobuf)
    except ImportError:
        print("SKIP: python3-protobuf is not installed for /usr/bin/python3 (apt-get install python3-protobuf)")
        sys.exit(SKIP)
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    generate_python(protoc, proto_dir, os.path.join(work, "generated"))
    from ioct.v1 import common_pb2, operator_pb2

    key_file = os.path.join(work, "approval.key")
    with open(os.open(key_file, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), "w") as f:
        f.write("%064x\n" % random.getrandbits(256))
    truth_file = os.path.join(work, "robot_truth.json")
    joints = [{"name": a, "axis": a, "node_id": n + 1, "counts_per_um": 10, "min_position_um": -20000,
               "max_position_um": 20000} for n, a in enumerate("xyz")]
    limits = {"max_speed_um_per_s": 1000, "max_accel_um_per_s2": 5000}
    slow = {"max_speed_um_per_s": 300, "max_accel_um_per_s2": 5000}
    # As the demo's bench sets the controller (tools/demo/process_bench.cc): generous timeouts for a shared
    # small machine, and phase limits that cover the planner's speeds.
    with open(os.path.join(work, "controller.json"), "w") as f:
        json.dump({"joints": joints, "period_us": 2000, "heartbeat_timeout_ms": 1000, "tpdo_timeout_cycles": 100,
                   "following_error_limit_um": 300,
                   "phase_limits": {"FREE_SPACE": limits, "APPROACH": slow, "INSERTION": slow, "RETRACT": limits},
                   "drive_heartbeat_period_ms": 100, "drive_supervision_timeout_ms": 500,
                   "drive_rpdo_timeout_ms": 500, "safety_io_max_age_ms": 200, "approval_key_file": key_file}, f)
    pid = os.getpid()
    can = f"udp_multicast:239.74.166.{1 + pid % 250}:{21000 + pid % 20000}"
    controller_port, modbus_port, microscope_port = free_port(), free_port(), free_port()
    processes = {}

    def start(name, arguments):
        log = open(os.path.join(work, f"{name}.log"), "w")
        processes[name] = subprocess.Popen(arguments, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        return processes[name]

    def tail(name):
        return f"\n--- {name}.log ---\n" + open(os.path.join(work, f"{name}.log")).read()[-3000:]

    failures = []
    try:
        start("drive_sim", [f"{bin_dir}/ioct-drive-sim", "--can", can, "--nodes", "1,2,3", "--heartbeat-ms", "100",
                            "--initial-position-um", ",".join(str(v) for v in START_R_UM), "--error-mean-um", "2.5",
                            "--error-sd-um", "1.5", "--seed", "1", "--truth-file", truth_file, "--no-stdin"])
        start("modbus_sim", [f"{bin_dir}/ioct-modbus-sim", "--endpoint", f"tcp:127.0.0.1:{modbus_port}", "--deadman",
                             "1", "--approval", "1", "--no-stdin"])
        if not wait_for_log(os.path.join(work, "drive_sim.log"), "serving nodes", 10, processes["drive_sim"]):
            raise RuntimeError("ioct-drive-sim did not start" + tail("drive_sim"))
        time.sleep(0.3)
        start("controller", [f"{bin_dir}/ioct-controller", "--config", os.path.join(work, "controller.json"),
                             "--listen", f"tcp:127.0.0.1:{controller_port}", "--can", can, "--modbus",
                             f"tcp:127.0.0.1:{modbus_port}"])
        if not wait_for_log(os.path.join(work, "controller.log"), "listening on", 20, processes["controller"]):
            raise RuntimeError("ioct-controller did not start" + tail("controller"))

        # The eye under the needle wherever the robot is: X_VR puts the robot's true tip at START_V_UM.
        p_R0 = read_truth(truth_file)
        R_VR = online_rotation_GR(THETA_Z_RAD)
        t_VR = tuple(START_V_UM[r] - sum(R_VR[r][c] * p_R0[c] for c in range(3)) for r in range(3))
        X = [R_VR[r] + [t_VR[r]] for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]
        with open(os.path.join(work, "mount.json"), "w") as f:
            json.dump({"X_VR": [v for row in X for v in row], "needle_direction_R": list(NEEDLE_DIRECTION_R),
                       "axis_nodes": [1, 2, 3]}, f)
        with open(os.path.join(work, "scene.json"), "w") as f:
            json.dump({"kind": "air", "seed": 5, "vitreous": {"present": False}, "retina": {"present": True}}, f)

        config = {"microscope": {"endpoint": f"tcp:127.0.0.1:{microscope_port}", "volume_timeout_ms": 60000},
                  "controller": {"endpoint": f"tcp:127.0.0.1:{controller_port}", "connect_timeout_ms": 5000},
                  "approval": {"key_file": key_file},
                  "models": {"bscan_model": "classical", "threads": 2},
                  # Air: the target need not be subretinal. One plan and one volume at rest keep the test short.
                  "navigation": {"require_subretinal_target": False, "staged": False, "volumes_at_rest": 1},
                  "operator": {"listen": "tcp:127.0.0.1:0", "state_period_ms": 100, "target_timeout_ms": 120000,
                               "approval_timeout_ms": 120000},
                  "log": {"file": "hostd.log"}}
        config_path = os.path.join(work, "hostd.json")
        with open(config_path, "w") as f:
            json.dump(config, f)
        # A microscope without a controller is a config error (exit 2, naming the key).
        lone_path = os.path.join(work, "hostd_no_controller.json")
        with open(lone_path, "w") as f:
            json.dump({k: v for k, v in config.items() if k not in ("controller", "log")}, f)
        lone = subprocess.run([f"{bin_dir}/ioct-hostd", "--config", lone_path], capture_output=True, text=True,
                              timeout=60)
        if lone.returncode != 2 or "controller.endpoint: missing" not in lone.stderr:
            failures.append(f"microscope without a controller: exit {lone.returncode}, {lone.stderr!r}")
        log_path = os.path.join(work, "hostd.log")
        hostd = start("hostd_stdout", [f"{bin_dir}/ioct-hostd", "--config", config_path])
        if not wait_for_log(log_path, r"operator API listening on tcp:127\.0\.0\.1:\d+", 60, hostd):
            raise RuntimeError(f"ioct-hostd did not start (exit {hostd.poll()})" + tail("hostd_stdout"))
        operator_port = int(re.search(r"operator API listening on tcp:127\.0\.0\.1:(\d+)", open(log_path).read())[1])
        start("microscope", ["/usr/bin/nice", "-n", "10", f"{bin_dir}/ioct-sim", "microscope", "--endpoint",
                             f"tcp:127.0.0.1:{microscope_port}", "--scene-file", os.path.join(work, "scene.json"),
                             "--mount-file", os.path.join(work, "mount.json"), "--truth-file", truth_file,
                             "--threads", "1", "--rate-hz", "20"])

        op = Operator(operator_pb2, common_pb2, operator_port, "run_hostd_navigation.py", lambda: tail("hostd_stdout"))

        # 1. A navigation to a target the surgeon picks; every plan shown is approved.
        t0 = time.monotonic()
        target = op.start_navigation("integration test: navigate")
        approved = set()
        while True:
            state = op.wait_state(lambda s: s.workflow_state in ("done", "aborted") or
                               (s.HasField("plan") and s.plan.plan_id not in approved), 300, "a plan or the end")
            if state.workflow_state in ("done", "aborted"):
                break
            print(f"plan {state.plan.plan_id} ({state.plan.stage}): {len(state.plan.segments)} segments, "
                  f"safe {state.plan.safe} {list(state.plan.safety_findings)}")
            approved.add(state.plan.plan_id)
            if not op.approve(state.plan.plan_id).ok:
                failures.append(f"approval of plan {state.plan.plan_id} refused")
        tip_R = read_truth(truth_file)
        tip_V = apply(R_VR, t_VR, tip_R)
        error_um = math.dist(tip_V, target)
        print(f"navigation: {state.workflow_state} in {time.monotonic() - t0:.0f} s; true tip "
              f"{[round(v, 1) for v in tip_V]} um in V, error {error_um:.1f} um; {state.controller.message}")
        if state.workflow_state != "done":
            failures.append(f"navigation ended {state.workflow_state}: {state.controller.message}")
        if not approved:
            failures.append("no plan was shown for approval")
        if error_um > MAX_ERROR_UM:
            failures.append(f"the robot's true tip is {error_um:.1f} um from the target (guard {MAX_ERROR_UM} um)")

        # 2. A second navigation, aborted while the robot moves: the controller stops the robot.
        op.start_navigation("integration test: abort during motion")
        state = op.wait_state(lambda s: s.HasField("plan"), 300, "the plan")
        op.approve(state.plan.plan_id)
        op.wait_state(lambda s: s.controller.is_busy, 60, "the robot moving")
        moving_from = read_truth(truth_file)
        reply = op.command(lambda c: setattr(c.abort, "reason", "integration test abort"))
        print(f"abort: {reply.message}")
        if not reply.ok:
            failures.append(f"abort refused: {reply.message}")
        stopped = op.wait_state(lambda s: not s.controller.is_busy, 10, "the robot stopped")
        at_abort = read_truth(truth_file)
        time.sleep(1.0)
        later = read_truth(truth_file)
        moved = math.dist(moving_from, at_abort)
        drift = math.dist(at_abort, later)
        print(f"abort: moved {moved:.1f} um before the stop, {drift:.2f} um in the second after it")
        if drift > MAX_DRIFT_UM:
            failures.append(f"the robot moved {drift:.1f} um in the second after the abort")
        state = op.wait_state(lambda s: s.workflow_state == "aborted", 60, "the navigation aborted")

        # 3. A navigation whose operator disconnects while the robot moves: the service aborts it. A
        # second client watches.
        watcher = Operator(operator_pb2, common_pb2, operator_port, "watcher", lambda: tail("hostd_stdout"))
        surgeon = Operator(operator_pb2, common_pb2, operator_port, "leaving surgeon", lambda: tail("hostd_stdout"))
        surgeon.start_navigation("integration test: operator lost during motion")
        state = surgeon.wait_state(lambda s: s.HasField("plan"), 300, "the plan")
        surgeon.approve(state.plan.plan_id)
        surgeon.wait_state(lambda s: s.controller.is_busy, 60, "the robot moving")
        surgeon.close()
        # The navigation ends aborted once the controller has stopped the robot (the watcher's older states,
        # of the second navigation, say aborted too: this one's name the lost operator).
        state = watcher.wait_state(lambda s: s.workflow_state == "aborted" and "operator link lost" in
                                   s.controller.message, 60, "the navigation aborted")
        at_loss = read_truth(truth_file)
        time.sleep(1.0)
        drift = math.dist(at_loss, read_truth(truth_file))
        print(f"operator lost: navigation {state.workflow_state}, {drift:.2f} um in the second after the stop; "
              f"{state.controller.message}")
        if drift > MAX_DRIFT_UM:
            failures.append(f"the robot moved {drift:.1f} um in the second after the operator left")
        watcher.close()

        # 4. SIGTERM while the robot moves: Abort first, then ioct-hostd ends with exit 0.
        op.start_navigation("integration test: SIGTERM during motion")
        state = op.wait_state(lambda s: s.HasField("plan"), 300, "the plan")
        op.approve(state.plan.plan_id)
        op.wait_state(lambda s: s.controller.is_busy, 60, "the robot moving")
        hostd.send_signal(signal.SIGTERM)
        hostd.wait(timeout=60)
        at_stop = read_truth(truth_file)
        time.sleep(1.0)
        drift = math.dist(at_stop, read_truth(truth_file))
        print(f"SIGTERM during motion: exit {hostd.returncode}, {drift:.2f} um in the second after it ended")
        if hostd.returncode != 0:
            failures.append(f"ioct-hostd exited with {hostd.returncode} after SIGTERM")
        if drift > MAX_DRIFT_UM:
            failures.append(f"the robot moved {drift:.1f} um in the second after ioct-hostd ended")
        op.close()
    finally:
        for name, process in processes.items():
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        for name, process in processes.items():
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
    log = open(os.path.join(work, "hostd.log")).read()
    sys.stdout.write(log[-6000:])
    for expected in ("navigation: workflow", "abort sent to the controller (operator abort: integration test abort)",
                     "abort sent to the controller (operator link lost during motion", "navigation done",
                     "stopping: SIGTERM received", "abort sent to the controller (SIGTERM received)", "stopped"):
        if expected not in log:
            failures.append(f"log line '{expected}' missing")
    if failures:
        for failure in failures:
            print(f"FAIL: {failure}")
        sys.exit(1)
    print(f"ok: navigated to {error_um:.1f} um of the target; the abort, the lost operator and SIGTERM stopped "
          "the robot; exit 0 on SIGTERM")


if __name__ == "__main__":
    main()
