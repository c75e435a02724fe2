#!/usr/bin/python3
"""Exports a trained checkpoint to the host's model folder:
  NAME.onnx (opset 11, for OpenCV DNN), NAME.pt (TorchScript, for libtorch), NAME.json (sidecar:
  input size, classes, preprocessing), and the export-drift reference: NAME_drift_input.png (a stored
  simulator input at its original size, 8-bit, or 16-bit for projections; Segment() gets it times
  input_scale) with NAME_drift_probability.f32 (PyTorch's class probabilities on it,
  float32 little-endian, shape in NAME_drift.json), which tests/host/opencv_dnn_segmenter_test.cc
  compares with OpenCV's output (max abs difference <= 1e-4).

  /usr/bin/python3 tools/train/export.py --ckpt CKPT --drift-input PNG [--out host/models]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys

import cv2
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ioct_nets import build, probabilities, spec_from_json  # noqa: E402
from onnx_export import export_onnx, export_torchscript  # noqa: E402
from dataset import image01 as to_image01  # noqa: E402
from preprocessing import preprocess  # noqa: E402

DRIFT_TOLERANCE = 1e-4


def load_checkpoint(path: str):
    ckpt = torch.load(path, map_location="cpu")
    spec = spec_from_json(json.dumps(ckpt["spec"]))
    net = build(spec)
    net.load_state_dict(ckpt["state_dict"])
    return net.eval(), spec, ckpt


def torch_probabilities(net, spec, image01: np.ndarray) -> np.ndarray:
    x = torch.from_numpy(preprocess(image01, spec))[None, None]
    with torch.no_grad():
        return probabilities(net(x))[0].numpy()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--ckpt", required=True)
    p.add_argument("--drift-input", required=True, help="8-bit PNG input stored as the drift reference")
    p.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "../../host/models"))
    a = p.parse_args()
    net, spec, ckpt = load_checkpoint(a.ckpt)
    os.makedirs(a.out, exist_ok=True)
    base = os.path.join(a.out, spec.name)
    export_onnx(net, spec, base + ".onnx")
    export_torchscript(net, spec, base + ".pt")
    with open(base + ".json", "w") as f:
        json.dump(spec.sidecar(), f, indent=2)
        f.write("\n")

    stored = cv2.imread(a.drift_input, cv2.IMREAD_UNCHANGED)
    if stored is None or stored.ndim != 2:
        raise SystemExit(f"cannot read {a.drift_input} as a single-channel PNG")
    shutil.copyfile(a.drift_input, base + "_drift_input.png")
    image01 = to_image01(stored)
    input_scale = 1.0 / 255.0 if stored.dtype == np.uint8 else 1.0 / (255.0 * 256.0)
    reference = torch_probabilities(net, spec, image01).astype("<f4")
    reference.tofile(base + "_drift_probability.f32")
    with open(base + "_drift.json", "w") as f:
        json.dump({"input_png": spec.name + "_drift_input.png", "input_scale": input_scale,
                   "probability_f32": spec.name + "_drift_probability.f32",
                   "shape_chw": list(reference.shape), "tolerance": DRIFT_TOLERANCE,
                   "source": os.path.relpath(os.path.abspath(a.drift_input), os.path.dirname(os.path.dirname(os.path.abspath(a.drift_input))))}, f,
                  indent=2)
        f.write("\n")

    # Check here too, so a bad export fails at once rather than in CI.
    dnn = cv2.dnn.readNetFromONNX(base + ".onnx")
    dnn.setInput(preprocess(image01, spec)[None, None])
    logits = dnn.forward()[0]
    e = np.exp(logits - logits.max(axis=0, keepdims=True))
    opencv = e / e.sum(axis=0, keepdims=True)
    drift = float(np.abs(opencv - reference).max())
    scripted = torch.jit.load(base + ".pt")
    with torch.no_grad():
        ts = probabilities(scripted(torch.from_numpy(preprocess(image01, spec))[None, None]))[0].numpy()
    ts_drift = float(np.abs(ts - reference).max())
    sizes = {ext: os.path.getsize(base + ext) for ext in (".onnx", ".pt")}
    print(f"[{spec.name}] exported {base}.onnx ({sizes['.onnx'] / 1e6:.2f} MB), .pt "
          f"({sizes['.pt'] / 1e6:.2f} MB); max |OpenCV - PyTorch| = {drift:.2e}, "
          f"max |TorchScript - PyTorch| = {ts_drift:.2e}")
    return 0 if drift <= DRIFT_TOLERANCE and ts_drift <= DRIFT_TOLERANCE else 1


if __name__ == "__main__":
    sys.exit(main())
