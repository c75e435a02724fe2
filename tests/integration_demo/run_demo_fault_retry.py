#!/usr/bin/env python3
"""Injects a protective stop into a running ioct-demo and checks the recovery (issue 14): while the first
navigation's plan runs, the safety I/O module's alive counter is frozen for 0.6 s (the Modbus simulator's
control holding register 103, written here over Modbus/TCP by this script, an independent client). The
controller must latch IO_LOST and stop the plan; the demo's operator resets it (the signed FaultReset) and
runs the navigation again on the same eye. Checked: the stopped attempt is in the JSON with
"retried": true and the IO_LOST reason, the retry completes, and the counts say so.
Usage: run_demo_fault_retry.py IOCT_DEMO WORK_DIR"""
import json
import os
import re
import socket
import struct
import subprocess
import sys
import time

FREEZE_REGISTER = 103  # tools/modbus_sim: 1 stops the alive counter


def write_register(port, address, value):
    """Modbus/TCP function 6 (write single register), unit 1; returns when the echo arrived."""
    with socket.create_connection(("127.0.0.1", port), timeout=2.0) as s:
        s.sendall(struct.pack(">HHHBBHH", 1, 0, 6, 1, 6, address, value))
        reply = b""
        while len(reply) < 12:
            chunk = s.recv(12 - len(reply))
            if not chunk:
                raise RuntimeError("Modbus simulator closed the connection")
            reply += chunk
        if reply[7] != 6:
            raise RuntimeError(f"Modbus exception reply {reply.hex()}")


def wait_for_line(path, pattern, deadline):
    while time.monotonic() < deadline:
        if os.path.exists(path):
            with open(path) as f:
                for line in f:
                    match = re.search(pattern, line)
                    if match:
                        return match
        time.sleep(0.02)
    return None


def main():
    demo, work = os.path.abspath(sys.argv[1]), sys.argv[2]
    os.makedirs(work, exist_ok=True)
    run_dir = os.path.join(work, "run_retry")
    for name in ("modbus_sim.log", "controller.log"):
        if os.path.exists(os.path.join(run_dir, name)):
            os.remove(os.path.join(run_dir, name))
    json_path = os.path.join(work, "fault_retry.json")
    command = [demo, "--trials", "1", "--seed", "5", "--experiments", "air", "--json", json_path,
               "--plot", os.path.join(work, "fault_retry.png"), "--run-dir", "run_retry"]
    demo_process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=work)
    failures = []
    try:
        deadline = time.monotonic() + 300
        served = wait_for_line(os.path.join(run_dir, "modbus_sim.log"), r"serving the I/O module on tcp:[^:]+:(\d+)",
                               deadline)
        started = served and wait_for_line(os.path.join(run_dir, "controller.log"), r"plan (\d+) started", deadline)
        if not served or not started:
            failures.append("the demo's Modbus simulator or first plan never showed up in run_retry/")
        else:
            port = int(served.group(1))
            write_register(port, FREEZE_REGISTER, 1)
            time.sleep(0.6)
            write_register(port, FREEZE_REGISTER, 0)
            print(f"froze the alive counter for 0.6 s while plan {started.group(1)} ran")
        output, _ = demo_process.communicate(timeout=600)
    finally:
        if demo_process.poll() is None:
            demo_process.kill()
            demo_process.communicate()
    sys.stdout.write(output)
    if demo_process.returncode != 0:
        failures.append(f"ioct-demo exited with {demo_process.returncode} (0 expected: the retry completes)")
    if os.path.exists(json_path):
        with open(json_path) as f:
            result = json.load(f)
        trials = result["trials"]
        retried = [t for t in trials if t.get("retried")]
        final = [t for t in trials if not t.get("retried")]
        if result.get("attempts_retried_after_fault") != 1 or len(retried) != 1:
            failures.append(f"expected one retried attempt, JSON says {result.get('attempts_retried_after_fault')} "
                            f"and lists {len(retried)}")
        elif "IO_LOST" not in (retried[0].get("failure") or "") or retried[0]["ok"]:
            failures.append(f"the retried attempt does not name IO_LOST: {retried[0].get('failure')}")
        if len(final) != 1 or not final[0]["ok"] or final[0].get("attempt") != 1:
            failures.append(f"the retry did not complete: {final}")
        if result.get("controller_faults_acknowledged", 0) < 1:
            failures.append("no controller fault was acknowledged")
    else:
        failures.append("no JSON written")
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
