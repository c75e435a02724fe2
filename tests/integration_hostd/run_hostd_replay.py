#!/usr/bin/python3
"""ioct-hostd with --replay-once on volumes rendered by the simulator, driven by an operator client built
from proto/ioct/v1/operator.proto: every volume's pose arrives in the state stream (and lies near the
simulator's truth, which only this test reads), a projection and a virtual B-scan are served at the size
asked for, a target picked on the B-scan is taken, an approval is refused with the reason (no controller),
a client sending garbage is dropped while the first goes on, and SIGTERM ends the service with exit 0.
Usage: run_hostd_replay.py IOCT_HOSTD IOCT_SIM PROTOC PROTO_DIR WORK_DIR"""
import json
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time

from operator_client import Link, PROTOCOL_VERSION, generate_python

SKIP = 77
# (scene, seed) of the rendered volumes; one unreadable file sits between them in name order.
SCENES = [("air", 3), ("tissue", 6), ("air", 11)]
MAX_TIP_ERROR_UM = 150.0  # a regression guard on the replayed poses (2-15 um measured), not a goal


def fail(failures):
    for failure in failures:
        print(f"FAIL: {failure}")
    sys.exit(1)


def main():
    hostd, sim, protoc, proto_dir, work = sys.argv[1:6]
    try:
        import google.protobuf  # noqa: F401  (Debian's python3-protobuf)
    except ImportError:
        print("SKIP: python3-protobuf is not installed for /usr/bin/python3 (apt-get install python3-protobuf; "
              "tools/debian-packages.txt lists it)")
        sys.exit(SKIP)
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    generate_python(protoc, proto_dir, os.path.join(work, "generated"))
    from ioct.v1 import common_pb2, operator_pb2

    # The volumes: rendered into their own folders; only volume.nrrd goes into the replay folder, the truth
    # stays with this test.
    replay_dir = os.path.join(work, "replay")
    os.makedirs(replay_dir)
    truths = []
    for n, (scene, seed) in enumerate(SCENES):
        render_dir = os.path.join(work, f"render_{n}")
        subprocess.run([sim, "render", "--scene", scene, "--seed", str(seed), "--out", render_dir], check=True,
                       stdout=subprocess.DEVNULL, timeout=120)
        shutil.copy(os.path.join(render_dir, "volume.nrrd"), os.path.join(replay_dir, f"v{2 * n}.nrrd"))
        with open(os.path.join(render_dir, "truth.json")) as f:
            tip = json.load(f)["tip_um"]  # the pose's tip is in optical depth, as the volume's z
            truths.append((tip["x_um"], tip["y_um"], tip["z_optical_um"]))
    with open(os.path.join(replay_dir, "v1_broken.nrrd"), "w") as f:
        f.write("not a volume\n")

    # A bad config exits 2 and names the key; --help lists the options.
    bad_config = os.path.join(work, "bad.json")
    with open(bad_config, "w") as f:
        json.dump({"replay": {"path": replay_dir, "rate_hz": -1}}, f)
    bad = subprocess.run([hostd, "--config", bad_config], capture_output=True, text=True, timeout=30)
    failures = []
    if bad.returncode != 2 or "replay.rate_hz: -1 is not accepted" not in bad.stderr:
        failures.append(f"bad config: exit {bad.returncode}, stderr {bad.stderr!r}")
    usage = subprocess.run([hostd, "--help"], capture_output=True, text=True, timeout=30)
    if usage.returncode != 0 or "--replay-once" not in usage.stdout:
        failures.append(f"--help: exit {usage.returncode}, {usage.stdout!r}")

    log_path = os.path.join(work, "hostd.log")
    config_path = os.path.join(work, "hostd.json")
    with open(config_path, "w") as f:
        json.dump({"models": {"bscan_model": "classical", "threads": 2},
                   "operator": {"listen": "tcp:127.0.0.1:0", "state_period_ms": 200},
                   "log": {"file": "hostd.log"}}, f)
    process = subprocess.Popen([hostd, "--config", config_path, "--replay", replay_dir, "--replay-once",
                                "--replay-rate-hz", "2"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        endpoint = None
        deadline = time.monotonic() + 60
        while endpoint is None and time.monotonic() < deadline and process.poll() is None:
            if os.path.exists(log_path):
                found = re.search(r"operator API listening on tcp:127\.0\.0\.1:(\d+)", open(log_path).read())
                endpoint = int(found.group(1)) if found else None
            time.sleep(0.05)
        if endpoint is None:
            fail([f"ioct-hostd did not start (exit {process.poll()}): {process.communicate(timeout=10)[0]}"])
        link = Link(socket.create_connection(("127.0.0.1", endpoint), timeout=10))
        hello = link.receive(operator_pb2.HostToOperator, 10)
        if hello is None or not hello.HasField("hello") or hello.hello.role != common_pb2.ROLE_HOST:
            fail([f"no Hello from the host first: {hello}"])
        ours = operator_pb2.OperatorToHost()
        ours.hello.protocol_version = PROTOCOL_VERSION
        ours.hello.role = common_pb2.ROLE_OPERATOR
        ours.hello.name = "run_hostd_replay.py"
        link.send(ours)

        # The state stream: a pose for every replayed volume, then the end of the replay.
        poses, last_state = {}, None
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            message = link.receive(operator_pb2.HostToOperator, 5)
            if message is None or not message.HasField("state"):
                continue
            last_state = message.state
            if last_state.HasField("pose"):
                poses[last_state.pose.volume_id] = last_state.pose
            if last_state.source_finished and len(poses) >= len(SCENES):
                break
        if last_state is None:
            fail(["no ServiceState arrived"])
        print(f"states: {len(poses)} volumes with poses; last state {last_state.workflow_state}, "
              f"{last_state.volumes_received} volumes, finished {last_state.source_finished}")
        if sorted(poses) != list(range(1, len(SCENES) + 1)):
            failures.append(f"poses for volumes {sorted(poses)}, expected 1..{len(SCENES)}")
        if not last_state.source_finished:
            failures.append("the replay never said it finished")
        if last_state.workflow_state != "wait_for_target":
            failures.append(f"workflow state {last_state.workflow_state}, expected wait_for_target")
        if last_state.mode != "replay" or last_state.clock_offset.known:
            failures.append(f"mode {last_state.mode}, clock offset known {last_state.clock_offset.known}")
        if not any(f.code == "REPLAY_FILE_UNREADABLE" and "v1_broken.nrrd" in f.message for f in last_state.faults):
            failures.append(f"no fault for the unreadable file: {list(last_state.faults)}")
        for volume_id, pose in sorted(poses.items()):
            truth = truths[volume_id - 1]
            if pose.code != "ok":
                failures.append(f"volume {volume_id}: pose {pose.code} ({pose.message})")
                continue
            tip = (pose.tip_V_um.x_um, pose.tip_V_um.y_um, pose.tip_V_um.z_um)
            error_um = math.dist(tip, truth)
            print(f"volume {volume_id}: tip ({tip[0]:.1f}, {tip[1]:.1f}, {tip[2]:.1f}) um, error {error_um:.1f} um, "
                  f"covariance trace {sum(pose.tip_covariance_V_um2[0::4]):.1f} um^2, {pose.estimate_ms:.0f} ms")
            ilm_columns = sum(1 for z in pose.layers.ilm_depth_um if math.isfinite(z))
            print(f"volume {volume_id}: ILM found in {ilm_columns} of {len(pose.layers.ilm_depth_um)} columns")
            if SCENES[volume_id - 1][0] == "tissue" and ilm_columns == 0:
                failures.append(f"volume {volume_id} (tissue): no ILM in the pose's layers")
            if error_um > MAX_TIP_ERROR_UM or len(pose.tip_covariance_V_um2) != 9:
                failures.append(f"volume {volume_id}: tip error {error_um:.1f} um (guard {MAX_TIP_ERROR_UM}), "
                                f"{len(pose.tip_covariance_V_um2)} covariance values")

        def command(fill, command_id):
            request = operator_pb2.OperatorToHost()
            request.command.command_id = command_id
            fill(request.command)
            link.send(request)
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                message = link.receive(operator_pb2.HostToOperator, 5)
                if message is not None and message.HasField("reply") and message.reply.command_id == command_id:
                    return message.reply
            fail(failures + [f"no reply to command {command_id}"])

        def image_request(kind, max_width_px, encoding):
            def fill(c):
                c.image.kind, c.image.max_width_px, c.image.encoding = kind, max_width_px, encoding
            return fill
        reply = command(image_request(operator_pb2.IMAGE_KIND_AXIAL_PROJECTION, 250,
                                      operator_pb2.IMAGE_ENCODING_U8_RAW), 1)
        image = reply.image
        print(f"projection: {reply.message}; {image.width_px} x {image.height_px} px, {len(image.data)} bytes")
        if not reply.ok or (image.width_px, image.height_px) != (250, 25) or len(image.data) != 250 * 25:
            failures.append(f"projection image {image.width_px} x {image.height_px}, {len(image.data)} bytes: "
                            f"{reply.message}")
        if abs(image.spacing_x_um - 10.0) > 1e-9 or image.volume_id != len(SCENES):
            failures.append(f"projection spacing {image.spacing_x_um} um, volume {image.volume_id}")

        reply = command(image_request(operator_pb2.IMAGE_KIND_VIRTUAL_BSCAN, 200, operator_pb2.IMAGE_ENCODING_PNG),
                        2)
        shown = reply.image
        if not reply.ok or not shown.data.startswith(b"\x89PNG") or shown.width_px > 200:
            failures.append(f"virtual B-scan: ok {reply.ok}, {shown.width_px} x {shown.height_px}: {reply.message}")

        def pick(c):
            pixel = c.select_target.bscan_pixel
            pixel.volume_id = shown.volume_id
            pixel.image_width_px, pixel.image_height_px = shown.width_px, shown.height_px
            pixel.column_px, pixel.row_px = shown.width_px / 2, shown.height_px / 2
        reply = command(pick, 3)
        print(f"select target: {reply.message}")
        if not reply.ok or not reply.HasField("target_V_um"):
            failures.append(f"target pick on the B-scan refused: {reply.message}")

        # A second client that sends garbage is dropped; the first goes on.
        rogue = socket.create_connection(("127.0.0.1", endpoint), timeout=10)
        rogue.sendall(b"\xff" * 6 + b"garbage")
        rogue.settimeout(10)
        try:
            while rogue.recv(65536):
                pass
        except (ConnectionResetError, socket.timeout):
            pass
        rogue.close()

        def approve(c):
            c.approve_plan.plan_id = 1
        reply = command(approve, 4)
        print(f"approve: outcome {operator_pb2.CommandOutcome.Name(reply.outcome)}: {reply.message}")
        if reply.ok or reply.outcome != operator_pb2.COMMAND_OUTCOME_REFUSED or "no controller" not in reply.message:
            failures.append(f"approve not refused for want of a controller: {reply}")
        link.sock.close()

        process.send_signal(signal.SIGTERM)
        output, _ = process.communicate(timeout=30)
    except BaseException:
        process.kill()
        process.communicate()
        raise
    log = open(log_path).read()
    sys.stdout.write(log)
    if process.returncode != 0:
        failures.append(f"ioct-hostd exited with {process.returncode} after SIGTERM")
    for expected in ("stopping: SIGTERM received", "stopped", "replay finished: 3 of 4 files played once",
                     "dropped: ", "command 4 from"):
        if expected not in log:
            failures.append(f"log line '{expected}' missing")

    # In a loop (no --replay-once) the volumes come round again until SIGINT, which also ends it with 0.
    loop_log = os.path.join(work, "hostd_loop.log")
    loop = subprocess.Popen([hostd, "--config", config_path, "--replay", replay_dir, "--replay-rate-hz", "20"],
                            stdout=subprocess.DEVNULL, stderr=open(loop_log, "w"))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and loop.poll() is None and "volume 4 (" not in open(loop_log).read():
        time.sleep(0.05)
    loop.send_signal(signal.SIGINT)
    loop.wait(timeout=30)
    looped = open(loop_log).read()
    if loop.returncode != 0 or "stopping: SIGINT received" not in looped or "volume 4 (" not in looped:
        failures.append(f"looping replay: exit {loop.returncode}, log {looped[-2000:]!r}")
    elif "replay/v0.nrrd" not in looped.split("volume 4 (")[1].split("\n")[0]:
        failures.append("volume 4 of the loop is not the first file again")
    if failures:
        fail(failures)
    print(f"ok: {len(poses)} volumes with poses, images served, approval refused, exit 0 on SIGTERM and SIGINT")


if __name__ == "__main__":
    main()
