#!/usr/bin/python3
"""Evaluates the exported networks (host/models/*.onnx through OpenCV DNN, as the host runs them).

  evaluate.py sim --data DIR [--models host/models] [--overlays OUT]
      held-out simulator export: Dice per class; projection needle tip error (um, in the XY plane);
      B-scan ILM (top of the ILM band) and RPE (bottom of the RPE = Bruch's membrane) boundary mean
      absolute error (um, optical depth), over columns where both truth and prediction exist.
  evaluate.py heidelberg [--data /work/shared/data/heidelberg_vol] [--overlays OUT]
      real Heidelberg Spectralis B-scans against the device's ILM/BM lines (pixels of the scan).
  evaluate.py laves [--data /work/shared/data/laves_needle_oct] [--overlays OUT]
      real needle volumes in air: needle detection in the axial projection, against a bright-
      reflection threshold reference (Otsu, largest component).
Prints one JSON object with the figures (the model cards quote them).
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import struct
import sys
import zipfile

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dataset import fill_lost_rows, iter_samples  # noqa: E402
from ioct_nets import spec_from_json  # noqa: E402
from metrics import (bottom_edge, dice, input_from_network, needle_tip_um, softmax,  # noqa: E402
                     top_edge, truth_edges)
from preprocessing import labels_to_network, preprocess  # noqa: E402

MODELS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../host/models")
COLOURS = {1: (0, 0, 255), 2: (0, 255, 0), 3: (255, 128, 0)}  # BGR: needle red, ILM green, RPE blue


class Net:
    def __init__(self, models: str, name: str):
        self.spec = spec_from_json(open(os.path.join(models, name + ".json")).read())
        self.dnn = cv2.dnn.readNetFromONNX(os.path.join(models, name + ".onnx"))

    def __call__(self, image01: np.ndarray):
        """image in [0, 1] -> (probabilities (C, H, W), scale_x, scale_y)."""
        self.dnn.setInput(preprocess(image01, self.spec)[None, None])
        p = softmax(self.dnn.forward()[0])
        return (p, image01.shape[1] / self.spec.input_width_px,
                image01.shape[0] / self.spec.input_height_px)


def overlay(image01: np.ndarray, probability: np.ndarray, path: str, lines=()) -> None:
    """Input image with the argmax classes (network resolution, scaled up) blended in colour."""
    h, w = image01.shape
    base = cv2.cvtColor((np.clip(image01, 0, 1) * 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    labels = cv2.resize(probability.argmax(0).astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
    out = base.copy()
    for c, colour in COLOURS.items():
        if c < probability.shape[0]:
            out[labels == c] = (0.5 * out[labels == c] + 0.5 * np.array(colour)).astype(np.uint8)
    for xs, ys, colour in lines:
        ok = np.isfinite(ys)
        pts = np.stack([xs[ok], ys[ok]], 1).astype(np.int32)
        cv2.polylines(out, [pts], False, colour, 1)
    cv2.imwrite(path, out)


def mean_abs(a, b):
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.mean(np.abs(a[ok] - b[ok]))) if ok.any() else float("nan"), int(ok.sum())


def evaluate_sim(args) -> dict:
    count = 0
    projection, bscan = Net(args.models, "projection"), Net(args.models, "bscan")
    dice_p, tip_errors, missed = [], [], 0
    tip_by_scene: dict[str, list[float]] = {}
    dice_b = {1: [], 2: [], 3: []}
    ilm_err, rpe_err, columns = [], [], 0
    for n, s in enumerate(iter_samples(args.data, args.limit)):
        count += 1
        spacing = s.truth.get("spacing_um", [2.5, 25.0, 3.3])
        image = fill_lost_rows(s.projection, s.truth.get("lost_bscans", []))
        p, sx, sy = projection(image)
        truth = labels_to_network(s.needle_mask, projection.spec) == 1
        if truth.any():
            dice_p.append(dice(p[1] > 0.5, truth))
            tip = needle_tip_um(p[1], sx, sy, spacing[0], spacing[1], image.shape)
            tip_truth = s.truth.get("tip_voxel")
            if tip is None:
                missed += 1
            elif tip_truth is not None:
                tip_errors.append(float(np.hypot(tip[0] - tip_truth[0] * spacing[0],
                                                 tip[1] - tip_truth[1] * spacing[1])))
                tip_by_scene.setdefault(s.truth.get("scene_kind", "?"), []).append(tip_errors[-1])
        image_b = s.bscan
        pb, bx, by = bscan(image_b)
        truth_b = labels_to_network(s.bscan_labels, bscan.spec)
        for c in dice_b:
            if (truth_b == c).any():
                dice_b[c].append(dice(pb.argmax(0) == c, truth_b == c))
        w = bscan.spec.input_width_px
        u = np.arange(w)
        _, ilm_pred = input_from_network(u, top_edge(pb[2]), bx, by)
        _, rpe_pred = input_from_network(u, bottom_edge(pb[3]), bx, by)
        ilm_true = truth_edges(s.bscan_labels, 2, w, top=True)
        rpe_true = truth_edges(s.bscan_labels, 3, w, top=False)
        e_ilm, k = mean_abs(ilm_pred, ilm_true)
        e_rpe, _ = mean_abs(rpe_pred, rpe_true)
        if k:
            ilm_err.append(e_ilm * spacing[2])
            columns += k
        if np.isfinite(e_rpe):
            rpe_err.append(e_rpe * spacing[2])
        if args.overlays and n < 8:
            os.makedirs(args.overlays, exist_ok=True)
            overlay(image, p, os.path.join(args.overlays, f"sim_{s.name.replace('/', '_')}_projection.png"))
            x_in, _ = input_from_network(u, 0 * u, bx, by)
            overlay(image_b, pb, os.path.join(args.overlays, f"sim_{s.name.replace('/', '_')}_bscan.png"),
                    [(x_in, ilm_pred, (255, 255, 0)), (x_in, rpe_pred, (255, 0, 255))])
    q = lambda v, f: float(f(v)) if len(v) else float("nan")  # noqa: E731
    return {
        "samples": count,
        "projection": {"dice_needle_mean": q(dice_p, np.mean),
                       "tip_error_um_median": q(tip_errors, np.median),
                       "tip_error_um_mean": q(tip_errors, np.mean),
                       "tip_error_um_p90": q(tip_errors, lambda v: np.quantile(v, 0.9)),
                       "tip_error_um_median_by_scene": {k: float(np.median(v)) for k, v in tip_by_scene.items()},
                       "needle_missed": missed, "with_needle": len(dice_p)},
        "bscan": {"dice_needle_mean": q(dice_b[1], np.mean), "dice_ilm_mean": q(dice_b[2], np.mean),
                  "dice_rpe_mean": q(dice_b[3], np.mean),
                  "ilm_mae_um_mean": q(ilm_err, np.mean), "rpe_mae_um_mean": q(rpe_err, np.mean),
                  "ilm_mae_um_median": q(ilm_err, np.median),
                  "rpe_mae_um_median": q(rpe_err, np.median), "columns": columns},
    }


# --- real data ---------------------------------------------------------------------------------

def read_vol(path: str):
    """Heidelberg HSF-OCT-103 .vol: returns (bscans [n, SizeZ, SizeX] float32, scale_x_mm, scale_z_mm)."""
    with open(path, "rb") as f:
        header = f.read(2048)
        size_x, n_bscans, size_z = struct.unpack_from("<3i", header, 12)
        scale_x, _, scale_z = struct.unpack_from("<3d", header, 24)
        slo_x, slo_y = struct.unpack_from("<2i", header, 48)
        bscan_header = struct.unpack_from("<i", header, 100)[0]
        f.seek(2048 + slo_x * slo_y)
        out = []
        for _ in range(n_bscans):
            f.seek(bscan_header, 1)
            out.append(np.frombuffer(f.read(4 * size_x * size_z), "<f4").reshape(size_z, size_x))
    return np.stack(out), scale_x, scale_z


def evaluate_heidelberg(args) -> dict:
    bscan = Net(args.models, "bscan")
    spacing_z_um = 3.3  # the network was trained at the default iOCT sampling (DESIGN.md)
    window_mm = 2.5     # the default scan width; windows of that width across the B-scan
    results = {}
    ilm_all, bm_all = [], []
    for vol in sorted(glob.glob(os.path.join(args.data, "*.vol"))):
        name = os.path.basename(vol)[:-4]
        scans, scale_x_mm, scale_z_mm = read_vol(vol)
        raw = scans[0].astype(np.float64)
        raw[~np.isfinite(raw) | (raw > 1e30)] = 0.0
        display = np.clip(raw, 0, 1) ** 0.25
        lines = np.genfromtxt(vol[:-4] + "_segmentation.csv", delimiter=",", names=True)
        # Resample depth to 3.3 um per row, pad to 1024 rows (the iOCT A-scan length).
        factor = scale_z_mm * 1000.0 / spacing_z_um
        rows = int(round(display.shape[0] * factor))
        resampled = cv2.resize(display.astype(np.float32), (display.shape[1], rows),
                               interpolation=cv2.INTER_LINEAR)
        image = np.zeros((1024, display.shape[1]), np.float32)
        image[:min(rows, 1024)] = resampled[:1024]
        width = int(round(window_mm / scale_x_mm))
        ilm_e, bm_e, needle_fraction = [], [], []
        for w0 in range(0, display.shape[1] - width + 1, width):
            crop = image[:, w0:w0 + width]
            p, sx, sy = bscan(crop)
            u = np.arange(bscan.spec.input_width_px)
            _, ilm = input_from_network(u, top_edge(p[2]), sx, sy)
            _, bm = input_from_network(u, bottom_edge(p[3]), sx, sy)
            # device lines, averaged over each network column's input columns, in scan pixels
            bounds = np.linspace(0, width, len(u) + 1).round().astype(int)
            dev_ilm = np.array([np.mean(lines["ILM"][w0 + a:w0 + b]) for a, b in zip(bounds, bounds[1:])])
            dev_bm = np.array([np.mean(lines["BM"][w0 + a:w0 + b]) for a, b in zip(bounds, bounds[1:])])
            # network rows (3.3 um) -> scan rows; the device's lines are pixel-centre positions
            needle_fraction.append(float((p.argmax(0) == 1).mean()))
            ilm_e.extend(np.abs(ilm / factor - dev_ilm)[np.isfinite(ilm) & np.isfinite(dev_ilm)])
            bm_e.extend(np.abs(bm / factor - dev_bm)[np.isfinite(bm) & np.isfinite(dev_bm)])
            if args.overlays:
                os.makedirs(args.overlays, exist_ok=True)
                x_in, _ = input_from_network(u, 0 * u, sx, sy)
                overlay(crop, p, os.path.join(args.overlays, f"heidelberg_{name}_{w0}.png"),
                        [(x_in, ilm, (255, 255, 0)), (x_in, bm, (255, 0, 255)),
                         (x_in, dev_ilm * factor, (255, 255, 255)), (x_in, dev_bm * factor, (255, 255, 255))])
        valid_columns = int(np.isfinite(lines["ILM"]).sum())
        results[name] = {"ilm_mae_px": float(np.mean(ilm_e)) if ilm_e else float("nan"),
                         "bm_mae_px": float(np.mean(bm_e)) if bm_e else float("nan"),
                         "ilm_columns": len(ilm_e), "bm_columns": len(bm_e),
                         "device_columns": valid_columns,
                         "needle_pixel_fraction": float(np.mean(needle_fraction)), "scale_z_um": scale_z_mm * 1000}
        ilm_all += ilm_e
        bm_all += bm_e
    results["all"] = {"ilm_mae_px": float(np.mean(ilm_all)), "bm_mae_px": float(np.mean(bm_all)),
                      "ilm_median_px": float(np.median(ilm_all)), "bm_median_px": float(np.median(bm_all))}
    return results


def read_laves(path: str) -> np.ndarray:
    with zipfile.ZipFile(path) as z:
        with z.open("data.npy") as f:
            return np.lib.format.read_array(f)


def evaluate_laves(args) -> dict:
    projection = Net(args.models, "projection")
    out = {"volumes": 0, "detected": 0, "dice_vs_threshold": [], "tip_distance_px": []}
    for path in sorted(glob.glob(os.path.join(args.data, "volumes", "*.npz"))):
        volume = read_laves(path)  # (512 depth, 64, 64)
        image = volume[8:].astype(np.float32).mean(axis=0) / 255.0  # skip the top artefact rows
        image = (image - image.min()) / max(image.max() - image.min(), 1e-6)
        p, sx, sy = projection(image)
        mask = cv2.resize((p[1] > 0.5).astype(np.uint8), image.shape[::-1], interpolation=cv2.INTER_NEAREST)
        _, ref = cv2.threshold((image * 255).astype(np.uint8), 0, 1, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        n, cc, stats, _ = cv2.connectedComponentsWithStats(ref)
        if n > 1:
            ref = (cc == 1 + np.argmax(stats[1:, cv2.CC_STAT_AREA])).astype(np.uint8)
        out["volumes"] += 1
        if mask.sum() >= 4:
            out["detected"] += 1
        out["dice_vs_threshold"].append(dice(mask > 0, ref > 0))
        tip = needle_tip_um(p[1], sx, sy, 1.0, 1.0, image.shape)
        ref_tip = needle_tip_um(cv2.resize(ref.astype(np.float32), (projection.spec.input_width_px,
                                                                     projection.spec.input_height_px)),
                                sx, sy, 1.0, 1.0, image.shape)
        if tip and ref_tip:
            out["tip_distance_px"].append(float(np.hypot(tip[0] - ref_tip[0], tip[1] - ref_tip[1])))
        if args.overlays:
            os.makedirs(args.overlays, exist_ok=True)
            big = cv2.resize(image, (256, 256), interpolation=cv2.INTER_NEAREST)
            overlay(big, p, os.path.join(args.overlays, "laves_" + os.path.basename(path)[:-4] + ".png"))
    out["dice_vs_threshold_mean"] = float(np.nanmean(out["dice_vs_threshold"]))
    if out["tip_distance_px"]:
        out["tip_distance_px_median"] = float(np.median(out["tip_distance_px"]))
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("what", choices=["sim", "heidelberg", "laves"])
    p.add_argument("--data")
    p.add_argument("--models", default=MODELS)
    p.add_argument("--overlays", help="folder for PNG overlays of predictions")
    p.add_argument("--limit", type=int)
    a = p.parse_args()
    cv2.setNumThreads(2)
    defaults = {"heidelberg": "/work/shared/data/heidelberg_vol", "laves": "/work/shared/data/laves_needle_oct"}
    a.data = a.data or defaults.get(a.what)
    result = {"sim": evaluate_sim, "heidelberg": evaluate_heidelberg, "laves": evaluate_laves}[a.what](a)
    print(json.dumps(result, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
