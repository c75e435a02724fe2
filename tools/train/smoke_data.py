#!/usr/bin/python3
"""Writes a tiny synthetic dataset in the layout of `ioct-sim dataset` (DIR/projection/NNNNN.png
16-bit, projection_mask/, bscan/, bscan_label/, meta/NNNNN.json) to smoke-test the training and
export scripts without the simulator. Not for training the shipped models.

  /usr/bin/python3 tools/train/smoke_data.py --out DIR --count N --seed S
"""
import argparse
import json
import os

import cv2
import numpy as np


def one(rng: np.random.Generator, root: str, name: str) -> None:
    for folder in ("projection", "projection_mask", "bscan", "bscan_label", "meta"):
        os.makedirs(os.path.join(root, folder), exist_ok=True)
    # projection: 100 B-scans x 1000 A-scans, a dark needle shadow entering from the left border
    yy, xx = np.mgrid[0:100, 0:1000].astype(np.float32)
    theta = rng.uniform(-0.6, 0.6)
    tip_x, tip_y = rng.uniform(300, 800), rng.uniform(30, 70)
    # in micrometres: x 2.5 um, y 25 um per pixel
    dx, dy = (xx - tip_x) * 2.5, (yy - tip_y) * 25.0
    along = dx * np.cos(theta) + dy * np.sin(theta)
    across = -dx * np.sin(theta) + dy * np.cos(theta)
    mask = (np.abs(across) < 55.0) & (along < 0)
    projection = 0.45 + 0.05 * rng.standard_normal((100, 1000))
    projection[mask] *= 0.3
    cv2.imwrite(f"{root}/projection/{name}.png", np.clip(projection * 65280, 0, 65535).astype(np.uint16))
    cv2.imwrite(f"{root}/projection_mask/{name}.png", mask.astype(np.uint8))
    # virtual B-scan: 1024 rows, 500 columns, retina band and a needle above it
    cols = 500
    ilm = (500 + 40 * np.sin(np.linspace(0, 3, cols) + rng.uniform(0, 6))).astype(int)
    labels = np.zeros((1024, cols), np.uint8)
    image = 0.05 * np.ones((1024, cols), np.float32)
    for c in range(cols):
        image[ilm[c]:ilm[c] + 75, c] = 0.4
        labels[ilm[c]:ilm[c] + 3, c] = 2
        image[ilm[c] + 68:ilm[c] + 76, c] = 0.9
        labels[ilm[c] + 68:ilm[c] + 76, c] = 3
    tip_c = int(rng.uniform(200, 450))
    needle_top = int(ilm[tip_c] - rng.uniform(40, 200))
    image[needle_top:needle_top + 6, :tip_c] = 1.0
    labels[needle_top:needle_top + 33, :tip_c] = 1
    image[needle_top + 33:, :tip_c] *= 0.1
    labels[(labels > 1) & (np.arange(cols)[None, :] < tip_c)] = 0
    image *= rng.gamma(8.0, 1 / 8.0, image.shape)
    cv2.imwrite(f"{root}/bscan/{name}.png", np.clip(image * 255, 0, 255).astype(np.uint8))
    cv2.imwrite(f"{root}/bscan_label/{name}.png", labels)
    json.dump({"tip_voxel": [tip_x, tip_y, needle_top + 16.0], "theta_z_rad": theta,
               "spacing_um": [2.5, 25.0, 3.3]}, open(f"{root}/meta/{name}.json", "w"))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--out", required=True)
    p.add_argument("--count", type=int, default=40)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()
    rng = np.random.default_rng(a.seed)
    for n in range(a.count):
        one(rng, a.out, f"{n:05d}")


if __name__ == "__main__":
    main()
