#!/usr/bin/env python3
"""Python reference of the paper's pose steps, for the speed comparison of issue 5 (not used at run time).

The steps as Dehghani et al. describe them, written the way a Python prototype would be: numpy mean for
the axial projection, the PyTorch networks (our trained TorchScript models, so both sides run the same
networks), sklearn's HuberRegressor for the line fits, scipy's map_coordinates for the virtual B-scan.
It prints one JSON object with the median time of each step over --runs runs (after --warmup runs) and
the pose it found, so tools/eval_pose/compare_with_python.sh can put it next to `ioct-host estimate`.

Needs Debian's python3-numpy, python3-scipy, python3-sklearn, python3-torch (tools/setup.sh --training).
Run with /usr/bin/python3.
"""
import argparse
import gzip
import json
import math
import os
import time
import zlib

import numpy as np
import torch
import torch.nn.functional as F
from scipy.ndimage import map_coordinates
from sklearn.linear_model import HuberRegressor

MODELS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "host", "models")


def read_nrrd(path):
    """Our NRRD files (host/nrrd_io.h): sizes Z X Y, uint8, raw or gzip. Returns (j, i, k) array, spacing."""
    raw = open(path, "rb").read()
    end = raw.index(b"\n\n")
    fields = {}
    for line in raw[:end].decode().splitlines()[1:]:
        if line.startswith("#") or ":" not in line:
            continue
        key, value = line.split(":", 1)
        fields[key.strip()] = value.strip().lstrip("=").strip()
    sizes = [int(v) for v in fields["sizes"].split()]
    data = raw[end + 2:]
    if fields.get("encoding") == "gzip":
        data = zlib.decompress(data, 31)
    dtype = np.uint16 if "16" in fields["type"] else np.uint8
    volume = np.frombuffer(data, dtype).reshape(sizes[2], sizes[1], sizes[0])
    directions = fields["space directions"].replace("(", "").replace(")", " ").split()
    vectors = [np.array([float(x) for x in d.split(",")]) for d in directions]
    spacing_kij_um = [np.linalg.norm(v) * 1000.0 for v in vectors]
    return volume, (spacing_kij_um[1], spacing_kij_um[2], spacing_kij_um[0])


def load_net(name):
    spec = json.load(open(os.path.join(MODELS, name + ".json")))
    net = torch.jit.load(os.path.join(MODELS, name + ".pt"))
    net.eval()
    return net, spec


def segment(net, spec, image01):
    """Resize to the network input, standardise, run, softmax, back to the input size."""
    x = torch.from_numpy(np.ascontiguousarray(image01, dtype=np.float32))[None, None]
    x = F.interpolate(x, size=(spec["input_height_px"], spec["input_width_px"]), mode="area")
    x = (x - x.mean()) / max(float(x.std(unbiased=False)), spec["std_floor"])
    with torch.no_grad():
        p = torch.softmax(net(x), dim=1)
    p = F.interpolate(p, size=image01.shape, mode="bilinear", align_corners=False)
    return p[0].numpy()


def top_points(probability, fraction=0.01):
    flat = probability.ravel()
    count = max(int(flat.size * fraction), 10)
    index = np.argpartition(flat, -count)[-count:]
    index = index[flat[index] > 0.5]
    return np.unravel_index(index, probability.shape)


def huber_line(a, b):
    """Fits b = slope * a + offset robustly (sklearn HuberRegressor, as a Python prototype would)."""
    model = HuberRegressor(epsilon=1.35, max_iter=100).fit(a.reshape(-1, 1), b)
    return float(model.coef_[0]), float(model.intercept_)


def estimate(volume, spacing, nets):
    (proj_net, proj_spec), (bscan_net, bscan_spec) = nets
    sx, sy, sz = spacing
    t = {}
    t0 = time.perf_counter()
    projection = volume.mean(axis=2) / 255.0  # rows j, columns i
    t["projection"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    needle = segment(proj_net, proj_spec, projection)[1]
    t["projection_network"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    rows, cols = top_points(needle)
    if rows.size < 10:
        return None, t
    x_um, y_um = cols * sx, rows * sy
    # Fit along the axis of larger extent for a well-conditioned regression.
    along_x = np.ptp(x_um) >= np.ptp(y_um)
    slope, offset = huber_line(x_um, y_um) if along_x else huber_line(y_um, x_um)
    direction = np.array([1.0, slope]) if along_x else np.array([slope, 1.0])
    direction /= np.linalg.norm(direction)
    centre = np.array([x_um.mean(), y_um.mean()])
    s = (np.stack([x_um, y_um], 1) - centre) @ direction
    tip_xy = centre + direction * s.max()
    theta_z = math.atan2(direction[0], direction[1])
    t["projection_fit"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    start_xy = centre + direction * s.min() - direction * 500.0
    end_xy = tip_xy + direction * 500.0
    length = np.linalg.norm(end_xy - start_xy)
    columns = int(length / sx) + 1
    u = np.linspace(0.0, 1.0, columns)
    xs = (start_xy[0] + u * (end_xy[0] - start_xy[0])) / sx
    ys = (start_xy[1] + u * (end_xy[1] - start_xy[1])) / sy
    depth = volume.shape[2]
    kk, cc = np.meshgrid(np.arange(depth), np.arange(columns), indexing="ij")
    coordinates = np.stack([ys[cc], xs[cc], kk])
    bscan = map_coordinates(volume, coordinates, order=1, mode="nearest").astype(np.float32) / 255.0
    t["virtual_bscan"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    probability = segment(bscan_net, bscan_spec, bscan)
    t["bscan_network"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    krows, kcols = top_points(probability[1])
    theta_y, tip_z = float("nan"), float("nan")
    if krows.size >= 10:
        slope, offset = huber_line(kcols * sx, krows * sz)
        theta_y = math.atan(slope)
        innermost = np.argmax(kcols)
        tip_z = krows[innermost] * sz
    t["bscan_fit"] = time.perf_counter() - t0
    return {"tip_xy_um": tip_xy.tolist(), "tip_z_um": tip_z, "theta_z_rad": theta_z, "theta_y_rad": theta_y}, t


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--volume", required=True, help="NRRD volume written by ioct-sim render")
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    volume, spacing = read_nrrd(args.volume)
    nets = (load_net("projection"), load_net("bscan"))
    times = []
    pose = None
    for n in range(args.warmup + args.runs):
        start = time.perf_counter()
        pose, steps = estimate(volume, spacing, nets)
        steps["total"] = time.perf_counter() - start
        if n >= args.warmup:
            times.append(steps)
    median_ms = {key: 1000.0 * float(np.median([t[key] for t in times if key in t])) for key in times[-1]}
    print(json.dumps({"implementation": "python-reference", "runs": args.runs, "timing_ms_median": median_ms,
                      "pose": pose}))


if __name__ == "__main__":
    main()
