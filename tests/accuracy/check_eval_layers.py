#!/usr/bin/env python3
"""Runs ioct-eval-layers on the three shared Heidelberg .vol B-scans (against the device's own ILM and BM
lines) and on 4 simulated tissue volumes (12 B-scans, against the renderer's truth) and fails when the
layer surfaces (host/layer_surfaces.h, issue 12) are worse than the issue's goals. Usage:
check_eval_layers.py IOCT_EVAL_LAYERS DATA_DIR WORK_DIR

Bounds: real ILM and BM median <= 2 px, found in >= 90 % of the device's columns (measured 2026-12-18:
0.62 / 1.26 px, 100 %); simulator ILM, RPE inner and BM median <= 1 px, under a metal needle's shadow
BM median <= 2 px (measured 0.64 / 0.28 / 0.52 px, 0.64 px). Without the real data the simulated part
still runs, and the real part is reported as skipped."""
import json
import os
import subprocess
import sys


def main():
    tool, data, work = sys.argv[1], sys.argv[2], sys.argv[3]
    os.makedirs(work, exist_ok=True)
    out = os.path.join(work, "eval_layers.json")
    vol_dir = os.path.join(data, "heidelberg_vol")
    vols = [os.path.join(vol_dir, f"Willis_B_716_{n}.vol") for n in (0, 2, 4)]
    have_real = all(os.path.isfile(v) for v in vols)
    command = [tool, "--sim-count", "4", "--seed", "6000", "--json", out]
    for v in vols if have_real else []:
        command += ["--vol", v]
    run = subprocess.run(command, capture_output=True, text=True, timeout=280)
    sys.stdout.write(run.stdout)
    sys.stderr.write(run.stderr)
    if run.returncode != 0:
        print(f"ioct-eval-layers exited with {run.returncode}")
        return 1
    with open(out) as f:
        groups = json.load(f)["groups"]
    failures = []

    def check(group, field, bound, at_least=False):
        value = groups.get(group, {}).get(field)
        bad = value is None or (value < bound if at_least else value > bound)
        if bad:
            failures.append(f"{group} {field} = {value}; expected {'>=' if at_least else '<='} {bound}")

    if have_real:
        for layer in ("ilm", "bm"):
            check(f"real/{layer}", "median_px", 2.0)
            check(f"real/{layer}", "found_fraction", 0.9, at_least=True)
    else:
        print(f"SKIP (real part): Heidelberg .vol files not found in {vol_dir}")
    for layer in ("ilm", "rpe_inner", "bm"):
        check(f"sim/clear/{layer}", "median_px", 1.0)
        check(f"sim/clear/{layer}", "found_fraction", 0.95, at_least=True)
    check("sim/under-needle/bm", "median_px", 2.0)
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
