#!/usr/bin/python3
"""Times candidate architectures with random weights in OpenCV DNN (the host's default engine), as
used to choose the shipped sizes (model cards, docs/networks.md).

  /usr/bin/python3 tools/train/arch_timing.py [--runs 30] [--threads 2]

Prints per candidate: parameters, ONNX size and the median and minimum forward time (ms). The
machine is shared: the minimum is the least disturbed figure; report the load with it.
"""
import argparse
import os
import sys
import tempfile
import time

import cv2
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ioct_nets import NetSpec, build, parameter_count  # noqa: E402
from onnx_export import export_onnx  # noqa: E402

P, B = ("background", "needle"), ("background", "needle", "ilm", "rpe")
CANDIDATES = [
    NetSpec("projection 128x128 (shipped)", 128, 128, P, (8, 16, 32, 48)),
    NetSpec("projection 128x128 separable", 128, 128, P, (8, 16, 32, 48), True),
    NetSpec("projection 256x256", 256, 256, P, (8, 16, 32, 48)),
    NetSpec("bscan 64x256 (shipped)", 64, 256, B, (8, 16, 32, 48)),
    NetSpec("bscan 64x256 separable", 64, 256, B, (8, 16, 32, 48), True),
    NetSpec("bscan 128x256", 128, 256, B, (8, 16, 32, 48)),
    NetSpec("bscan 128x256 16-64", 128, 256, B, (16, 32, 48, 64)),
    NetSpec("bscan 256x256 16-128", 256, 256, B, (16, 32, 64, 128)),
]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--runs", type=int, default=30)
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args()
    cv2.setNumThreads(a.threads)
    torch.manual_seed(0)
    print(f"load average {os.getloadavg()[0]:.1f}, OpenCV {cv2.__version__}, {a.threads} threads")
    with tempfile.TemporaryDirectory() as tmp:
        for spec in CANDIDATES:
            net = build(spec).eval()
            path = os.path.join(tmp, "candidate.onnx")
            export_onnx(net, spec, path)
            dnn = cv2.dnn.readNetFromONNX(path)
            x = np.random.default_rng(0).standard_normal(
                (1, 1, spec.input_height_px, spec.input_width_px)).astype(np.float32)
            dnn.setInput(x)
            dnn.forward()
            times = []
            for _ in range(a.runs):
                t = time.perf_counter()
                dnn.setInput(x)
                dnn.forward()
                times.append(time.perf_counter() - t)
            print(f"{spec.name:32s} {parameter_count(net):7d} params {os.path.getsize(path) / 1e6:5.2f} MB "
                  f"median {np.median(times) * 1e3:6.2f} ms  min {np.min(times) * 1e3:6.2f} ms", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
