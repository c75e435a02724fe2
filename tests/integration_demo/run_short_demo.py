#!/usr/bin/env python3
"""Runs ioct-demo for a few trials and checks its output: exit status, the printed table, the JSON
contract (per-trial scene, error_um, error_after_correction_um, timing_ms), bounds on the errors, and
that the robot really moved through the separate processes (controller, drive simulator, microscope).
Usage: run_short_demo.py IOCT_DEMO WORK_DIR"""
import json
import math
import os
import subprocess
import sys

# Regression guards within 2x of the documented figures (docs/results.md: after correction 7.4-9.7 um in
# air and 11.2-15.3 um in tissue for the full runs, against the goals of <= 10 and <= 12 um): 2 x 10 um in
# air, 2 x 12.5 um in tissue. This short run (seed 5, 3 trials, the separate processes, default staging) measured
# 11.9-12.1 um (air) and 18.6 um (tissue) after correction in four runs on the shared 2-core VM at a load
# average of about 6 (2026-12-22); the guards catch a broken loop or a staging that never re-plans (25.2 /
# 29.4 um with --single-plan in an earlier measurement), not run-to-run scatter. Trials that do not
# complete are reported by ioct-demo (exit status 3) and tolerated here as long as one trial per scene
# completes.
MAX_MEAN_ERROR_AFTER_CORRECTION_UM = {"air": 20.0, "tissue": 25.0}
TRIALS = 3


def main():
    demo, work = os.path.abspath(sys.argv[1]), sys.argv[2]  # it runs from work/
    os.makedirs(work, exist_ok=True)
    json_path = os.path.join(work, "short_demo.json")
    plot_path = os.path.join(work, "short_demo.png")
    command = [demo, "--trials", str(TRIALS), "--seed", "5", "--experiments", "accuracy,air,tissue",
               "--json", json_path, "--plot", plot_path, "--run-dir", "run"]  # relative, as the default is
    run = subprocess.run(command, capture_output=True, text=True, timeout=850, cwd=work)
    sys.stdout.write(run.stdout)
    sys.stderr.write(run.stderr)
    failures = []
    if run.returncode not in (0, 3):
        failures.append(f"ioct-demo exited with {run.returncode}")
    for line in ("navigation in air", "insertion near the RPE", "robot accuracy x"):
        if line not in run.stdout:
            failures.append(f"table row '{line}' missing")
    if not os.path.exists(plot_path):
        failures.append("no plot written")
    with open(json_path) as f:
        result = json.load(f)
    errors = {"air": [], "tissue": []}
    replanned = {"air": 0, "tissue": 0}  # staged execution: t_B planned again at J
    for record in result["trials"]:
        for key in ("scene", "error_um", "error_after_correction_um", "timing_ms", "attempt", "retried"):
            if key not in record:
                failures.append(f"trial record without '{key}': {record}")
        if record.get("retried"):
            print(f"note: {record['scene']} trial {record.get('trial')} attempt {record.get('attempt')} was stopped "
                  f"by a controller fault and run again: {record.get('failure')}")
            continue
        if not record.get("ok"):
            print(f"note: {record['scene']} trial {record.get('trial')} did not complete: {record.get('failure')}")
            continue
        for key in ("pose", "planning", "execution"):
            if not record["timing_ms"].get(key, -1) >= 0:
                failures.append(f"timing_ms.{key} missing or negative")
        error = record["error_after_correction_um"]
        if not (isinstance(error, (int, float)) and math.isfinite(error)):
            failures.append(f"error_after_correction_um not a finite number: {error}")
            continue
        errors[record["scene"]].append(error)
        replanned[record["scene"]] += 1 if record.get("replanned") else 0
    for scene, values in errors.items():
        if not values:
            failures.append(f"{scene}: no completed trial out of {TRIALS}")
            continue
        if result.get("staged") and replanned[scene] == 0:
            failures.append(f"{scene}: t_B was never planned again at J (every re-plan refused or failed)")
        mean = sum(values) / len(values)
        if mean > MAX_MEAN_ERROR_AFTER_CORRECTION_UM[scene]:
            failures.append(f"{scene}: mean error after correction {mean:.1f} um > "
                            f"{MAX_MEAN_ERROR_AFTER_CORRECTION_UM[scene]} um")
    # The separate processes: their logs, and the plans the controller executed.
    run_dir = os.path.join(work, "run")
    for log in ("controller.log", "drive_sim.log", "modbus_sim.log", "microscope_1.log"):
        if not os.path.exists(os.path.join(run_dir, log)):
            failures.append(f"no {log} in {run_dir}: the process was not started")
    with open(os.path.join(run_dir, "controller.log")) as f:
        completed = sum(1 for line in f if line.rstrip().endswith("completed") and "plan" in line)
    if completed < 3 * TRIALS:
        failures.append(f"the controller completed {completed} plans; at least {3 * TRIALS} jogs expected")
    with open(os.path.join(run_dir, "microscope_1.log")) as f:
        if "streaming to" not in f.read():
            failures.append("the microscope did not start streaming")
    if len(result["accuracy"]) != 3 * TRIALS:
        failures.append(f"accuracy: {len(result['accuracy'])} moves, expected {3 * TRIALS}")
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
