#!/usr/bin/env python3
"""Runs ioct-eval-pose on the first 60 files of the real validation split (../shared/data/
laves_needle_oct_train, every 5th file in name order; never used for tuning) and fails when the tips
follow the robot far worse than measured (docs/vision.md, issue 11). Usage:
check_real_consistency.py IOCT_EVAL_POSE DATA_DIR WORK_DIR

The figure is the leave-one-out RMS residual of the robot-to-volume fit (host/calibration: rotation,
per-axis scale, translation and tool offset), and the same with the OCT's depth drift over the
acquisition time (piecewise linear, 1 h knots: robot_consistency_depth_drift). Bounds: 2x the measured
figures (MEASURED_*: 2026-12-18 without the drift, 2026-12-22 with it), and a found rate of at least 85 % (tips at the border count as not found). Exits 77 (CTest
skip, with the reason printed) when the data directory is missing."""
import json
import os
import subprocess
import sys

MEASURED_LOO_RMS_UM = 34.7
MEASURED_DRIFT_LOO_RMS_UM = 27.7
MIN_FOUND_RATE = 0.85


def main():
    tool, data, work = sys.argv[1], sys.argv[2], sys.argv[3]
    volumes = os.path.join(data, "laves_needle_oct_train", "volumes")
    if not os.path.isdir(volumes):
        print(f"SKIP: real needle volumes not found at {volumes}")
        return 77
    os.makedirs(work, exist_ok=True)
    out = os.path.join(work, "real_consistency.json")
    command = [tool, "--count", "0", "--real-npz-dir", volumes, "--real-split", "validation",
               "--real-limit", "60", "--json", "--json-file", out]
    run = subprocess.run(command, capture_output=True, text=True, timeout=280)
    sys.stderr.write(run.stderr)
    if run.returncode != 0:
        print(f"ioct-eval-pose exited with {run.returncode}")
        return 1
    with open(out) as f:
        real = json.load(f)["real"]
    consistency = real["robot_consistency"]
    loo = consistency.get("leave_one_out_rms_um", float("inf"))
    drift_loo = real["robot_consistency_depth_drift"].get("leave_one_out_rms_um", float("inf"))
    found = real["found_rate"]
    print(f"validation (first 60): found {real['tips_found']} of {real['volumes']} ({found:.2f}), "
          f"leave-one-out RMS {loo:.1f} um, with the depth drift {drift_loo:.1f} um, "
          f"statuses {real['statuses']}")
    failures = []
    if not found >= MIN_FOUND_RATE:
        failures.append(f"found rate {found:.2f} < {MIN_FOUND_RATE}")
    if not loo <= 2.0 * MEASURED_LOO_RMS_UM:
        failures.append(f"leave-one-out RMS {loo:.1f} um > {2.0 * MEASURED_LOO_RMS_UM} um")
    if not drift_loo <= 2.0 * MEASURED_DRIFT_LOO_RMS_UM:
        failures.append(f"leave-one-out RMS with the depth drift {drift_loo:.1f} um > "
                        f"{2.0 * MEASURED_DRIFT_LOO_RMS_UM} um")
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
