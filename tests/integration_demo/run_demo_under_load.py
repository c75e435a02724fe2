#!/usr/bin/env python3
"""Runs a short ioct-demo beside background load and requires every trial to complete (issue 14, "a loop
that survives load"): `nice -n 19 stress-ng --vm 2 --vm-bytes 512M --cpu 2` takes both cores and churns
memory while the drive simulator, the controller, the microscope and the host run. Before the drive
simulator's step loop ran at SCHED_FIFO with its truth file written by a thread of its own, every trial
was lost to TPDO_LOST under this load on the 2-core VM.
Usage: run_demo_under_load.py IOCT_DEMO WORK_DIR. Exit 77 (skipped) without stress-ng."""
import json
import os
import shutil
import subprocess
import sys

SKIPPED = 77


def main():
    demo, work = os.path.abspath(sys.argv[1]), sys.argv[2]
    stress = shutil.which("stress-ng")
    if stress is None:
        print("skipped: stress-ng is not installed (tools/debian-packages.txt lists it; tools/setup.sh installs it)")
        return SKIPPED
    os.makedirs(work, exist_ok=True)
    json_path = os.path.join(work, "under_load.json")
    load = subprocess.Popen(["nice", "-n", "19", stress, "--vm", "2", "--vm-bytes", "512M", "--cpu", "2",
                             "--timeout", "840s"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        command = [demo, "--trials", "2", "--seed", "5", "--experiments", "air,tissue", "--tip-calibration", "4",
                   "--json", json_path, "--plot", os.path.join(work, "under_load.png"), "--run-dir", "run_load"]
        run = subprocess.run(command, capture_output=True, text=True, timeout=800, cwd=work)
    finally:
        load.terminate()
        load.wait()
    sys.stdout.write(run.stdout)
    sys.stderr.write(run.stderr)
    failures = []
    if run.returncode != 0:
        failures.append(f"ioct-demo exited with {run.returncode} under load (0 = every trial completed)")
    if os.path.exists(json_path):
        with open(json_path) as f:
            trials = json.load(f)["trials"]
        lost = [f"{t['scene']} {t['trial']}: {t['failure'][:200]}" for t in trials if not t["ok"]]
        failures.extend(f"trial lost: {reason}" for reason in lost)
        if len(trials) != 4:
            failures.append(f"{len(trials)} trials recorded, 4 expected")
    else:
        failures.append("no JSON written")
    drive_log = os.path.join(work, "run_load", "drive_sim.log")
    if os.path.exists(drive_log):
        with open(drive_log) as f:
            first = f.readline().strip()
        print("drive simulator:", first)
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
