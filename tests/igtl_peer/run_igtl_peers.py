#!/usr/bin/python3
"""ioct-hostd --replay FILE --igtl tcp:127.0.0.1:PORT against two independent OpenIGTLink peers:

1. a Python client written from the protocol description (igtl_client.py): the latest IMAGE, TRANSFORM,
   STATUS, STRING and POINT arrive at once on connect with good CRC-64s; the IMAGE's voxels are the replayed
   file's; the needle tip of NeedleTipToVolume, mapped through the IMAGE's own geometry, lands on the voxel of
   the tip the operator API reports; a Target POINT is taken (the operator API shows it); a version 2 message
   is read; a bad CRC and an oversize body each close their client and the others go on;
2. OpenIGTLink's own ReceiveClient example (built from Debian's openigtlink-examples), which prints an IMAGE
   and a TRANSFORM only when libOpenIGTLink's CRC check passes.

Usage: run_igtl_peers.py IOCT_HOSTD IOCT_SIM RECEIVE_CLIENT PROTOC PROTO_DIR WORK_DIR"""
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "integration_hostd"))
import igtl_client  # noqa: E402
from run_hostd_replay import Link, generate_python  # noqa: E402  (the operator API's framing)

SCENES = [("air", 3), ("tissue", 6)]
R_SV = np.diag([-1.0, 1.0, -1.0])  # V (um) -> Slicer RAS: p_S_mm = R_SV p_V_um / 1000 (docs/slicer.md)


def wait_for_log(path, pattern, process, timeout_s=60):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and process.poll() is None:
        if os.path.exists(path):
            found = re.search(pattern, open(path).read())
            if found:
                return found
        time.sleep(0.05)
    return None


def nrrd_voxels(path):
    data = open(path, "rb").read()
    return data[data.index(b"\n\n") + 2:]


def main():
    hostd, sim, receive_client, protoc, proto_dir, work = sys.argv[1:7]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    generate_python(protoc, proto_dir, os.path.join(work, "generated"))
    from ioct.v1 import common_pb2, operator_pb2

    replay_dir = os.path.join(work, "replay")
    os.makedirs(replay_dir)
    for n, (scene, seed) in enumerate(SCENES):
        render_dir = os.path.join(work, f"render_{n}")
        subprocess.run([sim, "render", "--scene", scene, "--seed", str(seed), "--out", render_dir], check=True,
                       stdout=subprocess.DEVNULL, timeout=120)
        shutil.copy(os.path.join(render_dir, "volume.nrrd"), os.path.join(replay_dir, f"v{n}.nrrd"))
    last_file = os.path.join(replay_dir, f"v{len(SCENES) - 1}.nrrd")

    log_path = os.path.join(work, "hostd.log")
    config_path = os.path.join(work, "hostd.json")
    with open(config_path, "w") as f:
        json.dump({"models": {"bscan_model": "classical", "threads": 2},
                   "operator": {"listen": "tcp:127.0.0.1:0", "state_period_ms": 200},
                   "igtl": {"listen": "tcp:127.0.0.1:18944"},  # the command line's --igtl replaces it
                   "log": {"file": "hostd.log"}}, f)
    process = subprocess.Popen([hostd, "--config", config_path, "--replay", replay_dir, "--replay-once",
                                "--replay-rate-hz", "2", "--igtl", "tcp:127.0.0.1:0"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    failures = []
    try:
        operator = wait_for_log(log_path, r"operator API listening on tcp:127\.0\.0\.1:(\d+)", process)
        igtl = wait_for_log(log_path, r"OpenIGTLink \(3D Slicer\) listening on tcp:127\.0\.0\.1:(\d+)", process)
        if operator is None or igtl is None:
            print(f"FAIL: ioct-hostd did not start (exit {process.poll()})")
            sys.exit(1)
        operator_port, igtl_port = int(operator.group(1)), int(igtl.group(1))

        link = Link(socket.create_connection(("127.0.0.1", operator_port), timeout=10))
        assert link.receive(operator_pb2.HostToOperator, 10).HasField("hello")
        hello = operator_pb2.OperatorToHost()
        hello.hello.protocol_version, hello.hello.role, hello.hello.name = 1, common_pb2.ROLE_OPERATOR, "run_igtl_peers.py"
        link.send(hello)

        def state_where(condition, timeout_s=120):
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                message = link.receive(operator_pb2.HostToOperator, 5)
                if message is not None and message.HasField("state") and condition(message.state):
                    return message.state
            return None

        state = state_where(lambda s: s.source_finished and s.pose.volume_id == len(SCENES))
        if state is None or state.pose.code != "ok":
            print(f"FAIL: no ok pose for volume {len(SCENES)} from the operator API: {state}")
            sys.exit(1)
        pose = state.pose
        tip_V_um = np.array([pose.tip_V_um.x_um, pose.tip_V_um.y_um, pose.tip_V_um.z_um])
        spacing_um = np.array([state.volume.spacing_x_um, state.volume.spacing_y_um, state.volume.spacing_z_um])
        print(f"operator API: volume {pose.volume_id}, tip {tip_V_um} um in V")

        # 1. The Python peer, connecting after the replay: the latest of everything at once.
        client = igtl_client.Client(igtl_port)
        transform_message = client.receive_from("TRANSFORM", "NeedleTipToVolume", 30)
        # The IMAGE of the pose's volume: the one with the TRANSFORM's timestamp (an IMAGE still being made when
        # this client connected follows the older one).
        image_message, deadline = None, time.monotonic() + 30
        while transform_message is not None and time.monotonic() < deadline:
            image_message = client.receive_from("IMAGE", "Volume", 30)
            if image_message is None or image_message.timestamp == transform_message.timestamp:
                break
        status_message = client.receive_from("STATUS", "NeedlePose", 10)
        workflow_message = client.receive_from("STRING", "WorkflowState", 10)
        target_message = client.receive_from("POINT", "Target", 10)
        if None in (image_message, transform_message, status_message, workflow_message, target_message):
            print("FAIL: the latest IMAGE, TRANSFORM, STATUS, STRING and POINT did not all arrive on connect")
            sys.exit(1)
        for message in (image_message, transform_message, status_message, workflow_message, target_message):
            if message.version != 1 or not message.crc_ok():
                failures.append(f"{message.type} {message.device}: version {message.version}, CRC ok {message.crc_ok()}")
        header, voxels = image_message.image()
        print(f"IMAGE: size {header['size']}, spacing {np.linalg.norm(header['axes'], axis=0)} mm, "
              f"centre {header['center']} mm")
        if header["scalar"] != 3 or header["coordinate"] != 1 or tuple(header["size"]) != (1024, 1000, 100):
            failures.append(f"IMAGE header {header}")
        if voxels.tobytes() != nrrd_voxels(last_file):
            failures.append("IMAGE voxels differ from the replayed file's")
        if transform_message.timestamp != image_message.timestamp:
            failures.append("TRANSFORM and IMAGE of one volume carry different timestamps")
        if status_message.status()["code"] != 1 or workflow_message.string() != "wait_for_target":
            failures.append(f"STATUS {status_message.status()}, workflow {workflow_message.string()}")
        X_SN = transform_message.transform()
        tip_S_mm = X_SN[0:3, 3]
        ijk = np.linalg.solve(header["axes"], tip_S_mm - header["center"]) + (np.array(header["size"]) - 1) / 2.0
        expected = (tip_V_um / spacing_um)[[2, 0, 1]]  # the IMAGE's axes are k, i, j
        print(f"tip through the IMAGE's geometry: voxel {ijk}; the operator API's tip: voxel {expected}")
        if not np.allclose(ijk, expected, atol=0.02) or not np.array_equal(np.round(ijk), np.round(expected)):
            failures.append(f"tip voxel {ijk} through the IMAGE, {expected} from the operator API")
        direction_V = np.array([pose.direction_V.x_um, pose.direction_V.y_um, pose.direction_V.z_um])
        if not np.allclose(X_SN[0:3, 0], R_SV @ direction_V, atol=1e-4):
            failures.append(f"x_N {X_SN[0:3, 0]} is not the needle direction {R_SV @ direction_V} in RAS")

        # A Target POINT (RAS mm), 100 um deeper than the tip: taken as if the operator had picked it.
        target_V_um = tip_V_um + np.array([0.0, 0.0, 100.0])
        target_S_mm = R_SV @ target_V_um / 1000.0
        client.send(igtl_client.pack("POINT", "Target", igtl_client.point_body(
            [("Target", "Target", (255, 0, 0, 255), tuple(target_S_mm), 0.05, "Volume")])))
        reply = client.receive_from("STATUS", "CommandReply", 10)
        echoed = client.receive_from("POINT", "Target", 10)
        print(f"Target: reply {reply.status() if reply else None}")
        if reply is None or reply.status()["code"] != 1 or reply.status()["name"] != "DONE":
            failures.append(f"Target POINT not taken: {reply.status() if reply else None}")
        if echoed is None or not echoed.points() or not np.allclose(echoed.points()[0]["position"], target_S_mm, atol=1e-6):
            failures.append(f"the taken target did not come back as POINT Target: {echoed.points() if echoed else None}")
        taken = state_where(lambda s: s.has_target, 10)
        if taken is None:
            failures.append("the operator API shows no target after the Target POINT")
        else:
            got = np.array([taken.target_V_um.x_um, taken.target_V_um.y_um, taken.target_V_um.z_um])
            print(f"operator API target: {got} um in V (sent {target_V_um})")
            if not np.allclose(got, target_V_um, atol=0.01):
                failures.append(f"operator API target {got}, sent {target_V_um}")

        # A version 2 STRING command: read (extended header and metadata skipped), and refused: not allowed.
        client.send(igtl_client.pack_v2("STRING", "Command", igtl_client.string_body("abort from Slicer"), b"meta"))
        reply = client.receive_from("STATUS", "CommandReply", 10)
        if reply is None or reply.status()["code"] != 5 or "igtl.string_commands" not in reply.status()["message"]:
            failures.append(f"version 2 STRING abort: {reply.status() if reply else None} (expected access denied)")

        # A bad CRC and an oversize body each close their own client; the first goes on.
        bad = igtl_client.Client(igtl_port)
        bad.send(igtl_client.pack("STRING", "Command", igtl_client.string_body("abort"), crc=12345))
        if not bad.closed_within(20):
            failures.append("a bad CRC did not close its client")
        big = igtl_client.Client(igtl_port)
        try:
            big.send(igtl_client.pack("STRING", "Command", b"\0" * (2 << 20)))
            closed = big.closed_within(20)
        except (ConnectionResetError, BrokenPipeError):
            closed = True  # closed on the header, while the body was still being sent
        if not closed:
            failures.append("an oversize body did not close its client")
        client.send(igtl_client.pack("POINT", "Target", igtl_client.point_body(
            [("Target", "Target", (255, 0, 0, 255), tuple(target_S_mm), 0.05, "Volume")])))
        if client.receive_from("STATUS", "CommandReply", 10) is None:
            failures.append("the first client stopped being served after the others were closed")
        client.close()

        # 2. OpenIGTLink's ReceiveClient example.
        peer = subprocess.Popen([receive_client, "127.0.0.1", str(igtl_port)], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        lines = []
        reader = threading.Thread(target=lambda: lines.extend(peer.stdout), daemon=True)
        reader.start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            text = "".join(lines)
            if "Dimensions" in text and re.search(r"TRANSFORM data type.\n=============\n(.*\n){4}=============", text):
                break
            time.sleep(0.1)
        peer.terminate()
        peer.wait(timeout=10)
        reader.join(timeout=5)
        output = "".join(lines)
        print("ReceiveClient:\n" + output[:3000])
        for expected_line in ("Device Name           : Volume", "Scalar Type           : 3",
                              "Dimensions            : (1024, 1000, 100)", "Receiving TRANSFORM data type.",
                              "Receiving POINT data type.", "String: wait_for_target"):
            if expected_line not in output:
                failures.append(f"ReceiveClient did not print '{expected_line}'")
        matrix = re.search(r"TRANSFORM data type.\n=============\n(.*)\n(.*)\n(.*)\n(.*)\n=============", output)
        if matrix is None:
            failures.append("ReceiveClient printed no TRANSFORM matrix (its CRC check failed, or none came)")
        else:
            printed = np.array([[float(v) for v in matrix.group(row).split(",")] for row in range(1, 5)])
            if not np.allclose(printed, X_SN, atol=1e-4):
                failures.append(f"ReceiveClient's matrix {printed} is not NeedleTipToVolume {X_SN}")

        link.sock.close()
        process.send_signal(signal.SIGTERM)
        process.communicate(timeout=30)
    except BaseException:
        process.kill()
        print(f"ioct-hostd (exit {process.poll()}):\n{process.communicate()[0]}")
        raise
    log = open(log_path).read()
    sys.stdout.write(log)
    if process.returncode != 0:
        failures.append(f"ioct-hostd exited with {process.returncode} after SIGTERM")
    for expected_log in ("igtl: client 1 connected", "dropped: bad CRC: STRING Command",
                         "dropped: oversize body: STRING Command", "stopped"):
        if expected_log not in log:
            failures.append(f"log line '{expected_log}' missing")
    if failures:
        for failure in failures:
            print(f"FAIL: {failure}")
        sys.exit(1)
    print("ok: IMAGE, TRANSFORM, STATUS, STRING and POINT to both peers; the tip on its voxel; Target taken")


if __name__ == "__main__":
    main()
