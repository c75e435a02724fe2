#!/usr/bin/env python3
"""Runs ioct-eval-pose on a few small simulated volumes and fails when the pose accuracy is far worse
than measured (docs/vision.md). Usage: check_eval_pose.py IOCT_EVAL_POSE WORK_DIR

The bounds are 2x the figures this run measured with the 3-D tip fit (issue 11, 2026-12-18, seed 1000,
10 volumes, width scale 0.5; narrow volumes are harder than the full width): 7 of 10 poses at 0 / 20 %
lost, median tip 20.6 / 25.0 um, metal needles 16.2 / 16.4 um, theta_z 0.56 / 0.31 deg; theta_y 0.40 /
0.46 deg since it comes from the shaft's surface (5.1 / 5.3 deg from the B-scan band before). A volume
without a pose counts as a failure (the found count), not as a missing sample."""
import json
import os
import subprocess
import sys

MAX_MEDIAN_TIP_UM = 50.0
MAX_MEDIAN_METAL_TIP_UM = 33.0
MAX_MEDIAN_THETA_Z_DEG = 1.2
MAX_MEDIAN_THETA_Y_DEG = 0.92
MIN_OK = 6  # of 10 per run (7 measured)


def main():
    tool, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    out = os.path.join(work, "eval_pose_smoke.json")
    command = [tool, "--count", "10", "--width-scale", "0.5", "--lost-fraction", "0.2", "--json",
               "--json-file", out]
    run = subprocess.run(command, capture_output=True, text=True, timeout=280)
    sys.stderr.write(run.stderr)
    if run.returncode != 0:
        print(f"ioct-eval-pose exited with {run.returncode}")
        return 1
    with open(out) as f:
        result = json.load(f)
    failures = []
    for sim in result["simulated"]:
        lost = sim["lost_fraction"]
        ok = sim["statuses"].get("ok", 0)
        tip = sim["tip_error_um"].get("median", float("inf"))
        theta_z = sim["theta_z_error_deg"].get("median", float("inf"))
        theta_y = sim["theta_y_error_deg"].get("median", float("inf"))
        metal = sim["found"].get("needle=metal", {}).get("tip_error_median_found_um", float("inf"))
        metal = float("inf") if metal == "inf" else metal
        print(f"lost {lost:.2f}: ok {ok}/10, median tip {tip:.1f} um, theta_z {theta_z:.2f} deg, "
              f"theta_y {theta_y:.2f} deg, statuses {sim['statuses']}")
        if ok < MIN_OK:
            failures.append(f"lost {lost}: only {ok} of 10 poses")
        if not tip <= MAX_MEDIAN_TIP_UM:
            failures.append(f"lost {lost}: median tip error {tip} um > {MAX_MEDIAN_TIP_UM}")
        if not metal <= MAX_MEDIAN_METAL_TIP_UM:
            failures.append(f"lost {lost}: median metal-needle tip error {metal} um > {MAX_MEDIAN_METAL_TIP_UM}")
        if not theta_z <= MAX_MEDIAN_THETA_Z_DEG:
            failures.append(f"lost {lost}: median theta_z error {theta_z} deg > {MAX_MEDIAN_THETA_Z_DEG}")
        if not theta_y <= MAX_MEDIAN_THETA_Y_DEG:
            failures.append(f"lost {lost}: median theta_y error {theta_y} deg > {MAX_MEDIAN_THETA_Y_DEG}")
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
