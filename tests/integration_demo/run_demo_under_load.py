#!/usr/bin/env python3
"""Runs a short ioct-demo beside background load and requires that no trial is lost to the load (issue 14,
"a loop that survives load"): `nice -n 19 stress-ng --vm 2 --vm-bytes 512M --cpu 2` takes both cores and churns
memory while the drive simulator, the controller, the microscope and the host run. Before the drive
simulator's step loop ran at SCHED_FIFO with its truth file written by a thread of its own, every trial
was lost to TPDO_LOST under this load on the 2-core VM. A trial lost to the controller (a latched fault, a
timeout, a rejected plan) or to the microscope fails the check; one the host refused for what it saw (a
pose not found, a plan refused as unsafe) is perception, not load, and is printed as a note. An attempt
stopped by a controller fault that the demo's operator reset (signed) and ran again ("retried") is
printed; the trial's last attempt decides.
Usage: run_demo_under_load.py IOCT_DEMO WORK_DIR. Exit 77 (skipped) without stress-ng."""
import json
import os
import shutil
import subprocess
import sys

SKIPPED = 77
# Words of a failure that the load can cause: the controller's protective stops, its refusals once
# stopped, timeouts, a microscope that delivered nothing.
LOAD_FAILURES = ("execution", "controller", "TPDO_LOST", "HEARTBEAT_LOST", "FOLLOWING_ERROR", "DRIVE_",
                 "BUS_OFF", "timeout", "timed out", "no volume", "microscope")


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
        command = [demo, "--trials", "2", "--seed", "5", "--experiments", "air,tissue",
                   "--json", json_path, "--plot", os.path.join(work, "under_load.png"), "--run-dir", "run_load"]
        run = subprocess.run(command, capture_output=True, text=True, timeout=800, cwd=work)
    finally:
        load.terminate()
        load.wait()
    sys.stdout.write(run.stdout)
    sys.stderr.write(run.stderr)
    failures = []
    if run.returncode not in (0, 3):  # 3: some trials did not complete, judged below
        failures.append(f"ioct-demo exited with {run.returncode} under load")
    if os.path.exists(json_path):
        with open(json_path) as f:
            trials = json.load(f)["trials"]
        retried = [t for t in trials if t.get("retried")]
        for t in retried:  # stopped by a controller fault, reset by the operator, run again: counted, not failed
            print(f"note: {t['scene']} {t['trial']} attempt {t['attempt']} stopped by a controller fault and run "
                  f"again: {t['failure'][:300]}")
        trials = [t for t in trials if not t.get("retried")]
        for t in trials:
            if t["ok"]:
                continue
            reason = f"{t['scene']} {t['trial']}: {t['failure'][:300]}"
            if any(word in t["failure"] for word in LOAD_FAILURES):
                failures.append(f"trial lost to the load: {reason}")
            else:
                print(f"note: trial refused by the host (perception, not load): {reason}")
        if len(trials) != 4:
            failures.append(f"{len(trials)} trials recorded, 4 expected")
    else:
        failures.append("no JSON written")
    drive_log = os.path.join(work, "run_load", "drive_sim.log")
    if os.path.exists(drive_log):
        with open(drive_log) as f:
            for line in f:
                if "SCHED_FIFO" in line or "warning" in line:
                    print("drive simulator:", line.strip())
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
