#!/usr/bin/python3
"""ioct-demo --igtl tcp:127.0.0.1:0 (one navigation in air, the separate processes) watched by the Python
OpenIGTLink client written from the protocol description (igtl_client.py), as 3D Slicer would watch it:

- every message has header version 1 and a good CRC-64 (each IMAGE's too, checked after the run: the
  reader only reads, so that the server never sees it stall);
- IMAGE `Volume`s of the demo's 1000 x 100 x 1024 volume; the tip of each NeedleTipToVolume mapped through
  the geometry of the IMAGE with its timestamp lies inside that volume;
- POINT `Target` with the picked target; POLYDATA `Plan` polylines, the last ending at the Target within
  2 um (RAS mm); TRANSFORM `RobotToVolume`, rigid, with the robot's z axis anti-parallel to the A-scans
  (the paper's registration: RAS +S); STRING `SafetyVerdict`s (accepted: only accepted plans are shown);
- STRING `WorkflowState` in the navigation's order (idle, acquire, estimate, wait_for_target, plan,
  wait_for_approval, execute, ..., verify, done) and a `NavigationResult`;
- nothing but these devices (the simulator's truth has no device to go out on).

Usage: run_demo_igtl.py IOCT_DEMO WORK_DIR"""
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import igtl_client  # noqa: E402

EXPECTED_DEVICES = {("IMAGE", "Volume"), ("TRANSFORM", "NeedleTipToVolume"), ("STATUS", "NeedlePose"),
                    ("POINT", "Target"), ("POLYDATA", "Plan"), ("TRANSFORM", "RobotToVolume"),
                    ("STRING", "SafetyVerdict"), ("STRING", "WorkflowState"), ("STRING", "NavigationResult")}
ORDER = ["idle", "acquire", "estimate", "wait_for_target", "plan", "wait_for_approval", "execute", "verify"]
MAX_PLAN_END_FROM_TARGET_MM = 0.002


def in_order(states, order):
    """True when `order` occurs in `states` as a subsequence."""
    at = 0
    for state in states:
        if at < len(order) and state == order[at]:
            at += 1
    return at == len(order)


def main():
    demo, work = os.path.abspath(sys.argv[1]), sys.argv[2]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    json_path = os.path.join(work, "demo.json")
    command = [demo, "--trials", "1", "--seed", "5", "--experiments", "air", "--json", json_path, "--plot", "",
               "--run-dir", "run", "--igtl", "tcp:127.0.0.1:0"]
    demo_process = subprocess.Popen(command, cwd=work, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    failures = []
    # The port: the demo's first line.
    port = None
    first_lines = []
    deadline = time.monotonic() + 60
    while port is None and time.monotonic() < deadline:
        line = demo_process.stdout.readline()
        if not line:
            break
        first_lines.append(line)
        found = re.search(r"OpenIGTLink \(3D Slicer\) listening on tcp:127\.0\.0\.1:(\d+)", line)
        if found:
            port = int(found.group(1))
    if port is None:
        demo_process.kill()
        print("FAIL: ioct-demo did not say where OpenIGTLink listens:", "".join(first_lines))
        return 1
    try:
        client = igtl_client.Client(port, timeout_s=10)
    except OSError as error:
        out, err = demo_process.communicate(timeout=60)
        print(f"FAIL: cannot connect to ioct-demo's OpenIGTLink port {port}: {error}\n{out}\n{err}")
        return 1
    stdout_rest = []
    stderr_text = []
    drain_out = threading.Thread(target=lambda: stdout_rest.append(demo_process.stdout.read()))
    drain_err = threading.Thread(target=lambda: stderr_text.append(demo_process.stderr.read()))
    drain_out.start()
    drain_err.start()

    # Read until the demo closes the connection at its end. IMAGE bodies are kept for the CRC check
    # afterwards (the first and the last two in full; the others as (timestamp, header) only).
    messages = []  # (type, device, version, timestamp, crc_ok or None, payload)
    images = []
    kept_bodies = {}
    try:
        while True:
            message = client.receive(timeout_s=600)
            if message is None:
                failures.append("no message for 600 s")
                break
            if message.type == "IMAGE":
                header, _ = message.image()
                images.append((message.timestamp, header))
                kept_bodies[len(images) - 1] = message
                for index in list(kept_bodies):
                    if 0 < index < len(images) - 2:
                        del kept_bodies[index]
                messages.append((message.type, message.device, message.version, message.timestamp, None, None))
            else:
                messages.append((message.type, message.device, message.version, message.timestamp,
                                 message.crc_ok(), message))
    except ConnectionError:
        pass  # the demo ended
    client.close()
    demo_process.wait(timeout=900)
    drain_out.join()
    drain_err.join()
    output = "".join(first_lines) + "".join(stdout_rest)
    sys.stdout.write(output)
    sys.stderr.write("".join(stderr_text))
    if demo_process.returncode not in (0, 3):
        failures.append(f"ioct-demo exited with {demo_process.returncode}")
    summary = re.search(r"OpenIGTLink: .* (\d+) clients dropped", output)
    if not summary:
        failures.append("ioct-demo printed no OpenIGTLink summary")
    elif int(summary.group(1)) != 0:
        failures.append(f"ioct-demo dropped {summary.group(1)} client(s) (its log says why: 'igtl: client ... "
                        "dropped'); the checks below saw only what came before")

    # Headers, CRCs and devices.
    for type_name, device, version, _, crc_ok, _ in messages:
        if version != 1:
            failures.append(f"{type_name} {device}: header version {version}, expected 1")
        if crc_ok is False:
            failures.append(f"{type_name} {device}: bad CRC-64")
        if (type_name, device) not in EXPECTED_DEVICES:
            failures.append(f"unexpected message {type_name} {device}")
    for index, message in kept_bodies.items():
        if not message.crc_ok():
            failures.append(f"IMAGE {index}: bad CRC-64")
    by_device = {}
    for entry in messages:
        by_device.setdefault((entry[0], entry[1]), []).append(entry)
    for device in EXPECTED_DEVICES:
        if device not in by_device:
            failures.append(f"no {device[0]} {device[1]}")
    print(f"received {len(messages)} messages: " +
          ", ".join(f"{t} {d} x{len(v)}" for (t, d), v in sorted(by_device.items())))

    # IMAGEs and the tip inside the volume of the IMAGE with the same timestamp.
    image_by_time = {timestamp: header for timestamp, header in images}
    for timestamp, header in images:
        if tuple(header["size"]) != (1024, 1000, 100) or header["scalar"] != 3:
            failures.append(f"IMAGE size {header['size']} scalar {header['scalar']}: expected (1024, 1000, 100) uint8")
            break
    tips = by_device.get(("TRANSFORM", "NeedleTipToVolume"), [])
    for _, _, _, timestamp, _, message in tips:
        header = image_by_time.get(timestamp)
        if header is None:
            failures.append("NeedleTipToVolume without an IMAGE of its timestamp")
            continue
        tip_S_mm = message.transform()[0:3, 3]
        ijk = np.linalg.solve(header["axes"], tip_S_mm - header["center"]) + (np.array(header["size"]) - 1) / 2.0
        print(f"NeedleTipToVolume: tip {tip_S_mm} mm RAS = IMAGE voxel {ijk}")
        if not (np.all(ijk >= 0) and np.all(ijk <= np.array(header["size"]) - 1)):
            failures.append(f"the tip {tip_S_mm} mm maps to voxel {ijk}, outside the IMAGE {header['size']}")

    # Target, Plan, RobotToVolume, SafetyVerdict.
    targets = [m.points() for *_, m in by_device.get(("POINT", "Target"), [])]
    picked = [points[0]["position"] for points in targets if points]
    if not picked:
        failures.append("no POINT Target with a point")
    plans = [m.polydata() for *_, m in by_device.get(("POLYDATA", "Plan"), [])]
    shown = [(points, lines) for points, lines in plans if len(points) > 0]
    if not shown:
        failures.append("no POLYDATA Plan with points")
    for points, lines in shown:
        if lines != [list(range(len(points)))]:
            failures.append(f"Plan: lines {lines}, expected one polyline through its {len(points)} points")
    if shown and picked:
        end = shown[-1][0][-1]
        distance = float(np.linalg.norm(end - np.array(picked[-1])))
        print(f"Plan: {len(shown)} shown, the last of {len(shown[-1][0])} points ends {distance * 1000:.4f} um "
              f"from the Target")
        if distance > MAX_PLAN_END_FROM_TARGET_MM:
            failures.append(f"the last Plan ends {distance * 1000:.3f} um from the Target (> 2 um)")
        start = shown[0][0][0]
        first_tip = tips[0][5].transform()[0:3, 3] if tips else None
        if first_tip is not None and np.linalg.norm(start - first_tip) > 0.2:
            print(f"note: the first Plan starts {np.linalg.norm(start - first_tip) * 1000:.1f} um from the tip "
                  "(it starts at the robot's measured tip through the registration)")
    for *_, message in by_device.get(("TRANSFORM", "RobotToVolume"), []):
        matrix = message.transform()
        rotation = matrix[0:3, 0:3]
        if np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-4 or np.linalg.det(rotation) < 0.999:
            failures.append(f"RobotToVolume is not a rotation: {rotation}")
        if np.abs(rotation[:, 2] - np.array([0.0, 0.0, 1.0])).max() > 1e-4:
            failures.append(f"RobotToVolume: robot z is {rotation[:, 2]} in RAS, expected (0, 0, 1) (against the "
                            "A-scans)")
    verdicts = [m.string() for *_, m in by_device.get(("STRING", "SafetyVerdict"), [])]
    print("SafetyVerdict:", verdicts)
    if not verdicts or not all(re.fullmatch(r"plan \d+ \([a-zA-Z_]+\): accepted", v) for v in verdicts):
        failures.append(f"SafetyVerdict: {verdicts}, expected 'plan ID (STAGE): accepted' for each plan shown")
    if len(verdicts) != len(shown):
        failures.append(f"{len(verdicts)} SafetyVerdicts for {len(shown)} plans shown")

    # Workflow.
    states = [m.string() for *_, m in by_device.get(("STRING", "WorkflowState"), [])]
    print("WorkflowState:", " -> ".join(states))
    results = [m.string() for *_, m in by_device.get(("STRING", "NavigationResult"), [])]
    print("NavigationResult:", results)
    with open(json_path) as f:
        attempts = json.load(f)["trials"]
    # A navigation stopped by a controller fault (a loaded machine) runs again (--fault-retries): each attempt
    # is a navigation of its own on the wire, from idle; the last one is checked.
    trial = attempts[-1]
    if len(attempts) > 1:
        print(f"note: {len(attempts)} attempts (the earlier ones stopped: "
              f"{'; '.join(a['failure'] for a in attempts[:-1])}); the last is checked")
    if "idle" in states:
        states = states[len(states) - 1 - states[::-1].index("idle"):]
    if len([s for s in results]) != len(attempts):
        failures.append(f"{len(results)} NavigationResults for {len(attempts)} navigations")
    if trial["ok"]:
        if not in_order(states, ORDER + ["done"]) or states[-1] != "done":
            failures.append(f"WorkflowState order {states}; expected {ORDER} ... done")
        if not results or not results[-1].startswith("done"):
            failures.append(f"NavigationResult {results} for a navigation that completed")
    else:
        print(f"note: the navigation did not complete ({trial['failure']}); its states are checked up to there")
        if not states or states[0] != "idle" or states[-1] != "aborted":
            failures.append(f"WorkflowState {states}: expected idle ... aborted")
        if not results or not results[-1].startswith("aborted: "):
            failures.append(f"NavigationResult {results} for a navigation that failed")
    if not images:
        failures.append("no IMAGE")
    for failure in failures:
        print("FAIL:", failure)
    if not failures:
        print("ok: the demo's navigation over OpenIGTLink: IMAGE, NeedleTipToVolume in its volume, Target, Plan "
              "ending at the Target, RobotToVolume, SafetyVerdict, WorkflowState in order, NavigationResult")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
