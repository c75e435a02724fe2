"""Reads the simulator's training export (`ioct-sim dataset --out DIR`, tools/sim) and applies the
augmentations that matter for real scans. Each sample: an axial projection PNG (rows = B-scans j,
columns = A-scans i) with its needle mask PNG, a needle-aligned virtual B-scan PNG (rows = depth)
with its label PNG (0 background, 1 needle, 2 ILM band, 3 RPE) and a JSON with the truth.
"""
from __future__ import annotations

import dataclasses
import glob
import json
import os
import zlib

import cv2
import numpy as np

from ioct_nets import NetSpec
from preprocessing import labels_to_network, preprocess, standardise, resize_axes


@dataclasses.dataclass
class Sample:
    name: str
    projection: np.ndarray      # float32 [0, 1] (B-scans, A-scans)
    needle_mask: np.ndarray     # uint8 0/1, same size
    bscan: np.ndarray           # float32 [0, 1] (depth, columns)
    bscan_labels: np.ndarray    # uint8 0..3, same size
    truth: dict


def _read_png(path: str) -> np.ndarray:
    image = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"cannot read {path}")
    if image.ndim == 3:
        image = image[:, :, 0]
    return image


def image01(png: np.ndarray) -> np.ndarray:
    """A stored image as the host's float input in [0, 1]: 8-bit PNGs are u8 samples (/ 255), 16-bit
    PNGs are the simulator's projections, mean u8 sample * 256 (/ (255 * 256))."""
    if png.dtype == np.uint16:
        return png.astype(np.float32) / np.float32(255.0 * 256.0)
    if png.dtype == np.uint8:
        return png.astype(np.float32) / np.float32(255.0)
    raise ValueError(f"expected an 8- or 16-bit image, got {png.dtype}")


def iter_samples(root: str, limit: int | None = None, skip: set[str] | frozenset = frozenset()):
    """Yields the samples of an export one at a time: DIR/projection/NNNNN.png (16-bit),
    DIR/projection_mask/NNNNN.png (0/1), DIR/bscan/NNNNN.png (8-bit), DIR/bscan_label/NNNNN.png
    (0..3), DIR/meta/NNNNN.json. Sample names are 'FOLDER/NNNNN'."""
    # The simulator writes the meta JSON last: a sample with a complete one has all its images.
    names = sorted(os.path.basename(f)[:-5] for f in glob.glob(os.path.join(root, "meta", "*.json")))
    folder_name = os.path.basename(os.path.normpath(root))
    for name in names[:limit]:
        if folder_name + "/" + name in skip:
            continue
        path = lambda folder, ext=".png": os.path.join(root, folder, name + ext)  # noqa: E731
        try:
            with open(path("meta", ".json")) as f:
                truth = json.load(f)
        except (OSError, json.JSONDecodeError):
            continue  # still being written
        yield Sample(folder_name + "/" + name,
                     image01(_read_png(path("projection"))),
                     (_read_png(path("projection_mask")) > 0).astype(np.uint8),
                     image01(_read_png(path("bscan"))),
                     _read_png(path("bscan_label")).astype(np.uint8), truth)


def load_samples(root: str, limit: int | None = None) -> list[Sample]:
    samples = list(iter_samples(root, limit))
    if not samples:
        raise ValueError(f"no samples under {root}/meta (expected an ioct-sim dataset export)")
    return samples


def is_validation(name: str, validation_fraction: float) -> bool:
    """Deterministic validation split by a hash of the sample name, stable as an export grows."""
    return zlib.crc32(name.encode()) % 1000 < validation_fraction * 1000


# ----------------------------------------------------------------------------------------------
# Augmentations, on the full-resolution [0, 1] image before preprocessing (as a real scan would
# arrive). Each is drawn independently with its own probability.

def _gain_and_noise(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    image = image * rng.uniform(0.6, 1.5)                       # intensity gain
    if rng.random() < 0.5:                                      # gamma (display curve, sensitivity)
        image = np.clip(image, 0, None) ** rng.uniform(0.8, 1.25)
    if rng.random() < 0.6:                                      # multiplicative speckle (gamma)
        shape = rng.uniform(4.0, 30.0)
        image = image * rng.gamma(shape, 1.0 / shape, image.shape).astype(np.float32)
    if rng.random() < 0.6:                                      # additive noise floor
        image = image + rng.normal(0.0, rng.uniform(0.005, 0.06), image.shape).astype(np.float32)
    if rng.random() < 0.3:                                      # blur (defocus, motion)
        sigma = rng.uniform(0.5, 2.0)
        image = cv2.GaussianBlur(image, (0, 0), sigmaX=sigma, sigmaY=sigma)
    return np.clip(image, 0.0, 1.0).astype(np.float32)


def fill_lost_rows(image: np.ndarray, lost: list[int] | np.ndarray) -> np.ndarray:
    """As the host does before the network (AxialProjection::FilledForNetwork): each lost B-scan row
    replaced by linear interpolation between the nearest present rows, or a copy of the one present
    neighbour at an edge; all zero when no row is present."""
    lost_set = set(int(j) for j in lost)
    if not lost_set:
        return image
    present = np.array([j for j in range(image.shape[0]) if j not in lost_set])
    out = image.copy()
    if len(present) == 0:
        out[:] = 0.0
        return out
    for j in sorted(lost_set):
        if not 0 <= j < image.shape[0]:
            continue
        after = present[present > j]
        before = present[present < j]
        if len(before) and len(after):
            a, b = before[-1], after[0]
            w = (j - a) / (b - a)
            out[j] = (1.0 - w) * image[a] + w * image[b]
        else:
            out[j] = image[before[-1]] if len(before) else image[after[0]]
    return out


def augment_projection(image: np.ndarray, mask: np.ndarray, rng: np.random.Generator):
    image = image.copy()
    mask = mask.copy()
    if rng.random() < 0.5:
        image, mask = image[:, ::-1], mask[:, ::-1]
    if rng.random() < 0.5:
        image, mask = image[::-1, :], mask[::-1, :]
    if rng.random() < 0.4:                                      # more lost B-scans
        rows = image.shape[0]
        lost = rng.choice(rows, size=int(rows * rng.uniform(0.02, 0.2)), replace=False)
        if rng.random() < 0.75:
            image = fill_lost_rows(image, lost)                 # as the host fills them
        else:
            for j in sorted(lost):                              # unfilled: zero or repeated frames
                image[j] = 0.0 if (rng.random() < 0.6 or j == 0) else image[j - 1]
    image = _gain_and_noise(image, rng)
    return np.ascontiguousarray(image), np.ascontiguousarray(mask)


def augment_bscan(image: np.ndarray, labels: np.ndarray, rng: np.random.Generator):
    image = image.copy()
    if rng.random() < 0.5:
        image, labels = image[:, ::-1], labels[:, ::-1]
    if rng.random() < 0.3:                                      # mirror (complex-conjugate) artefact
        shift = int(rng.integers(0, image.shape[0] // 3))
        mirrored = np.zeros_like(image)
        mirrored[: image.shape[0] - shift] = image[::-1][shift:]
        image = np.maximum(image, mirrored * rng.uniform(0.1, 0.5))
    if rng.random() < 0.3:                                      # lost B-scans: dark column stripes
        cols = image.shape[1]
        for _ in range(int(rng.integers(1, 4))):
            c0 = int(rng.integers(0, cols))
            image[:, c0:c0 + int(rng.integers(1, max(2, cols // 20)))] = 0.0
    image = _gain_and_noise(image, rng)
    return np.ascontiguousarray(image), np.ascontiguousarray(labels)


@dataclasses.dataclass
class Prepared:
    """A sample ready for training: the image at twice the network resolution (augmentations run
    there: cheap, and speckle stays finer than a network pixel; the projection keeps its B-scan
    rows so lost B-scans stay exact) and the labels at network resolution."""
    image: np.ndarray   # float32 [0, 1]
    labels: np.ndarray  # int64 (H, W)


def prepare(sample: Sample, spec: NetSpec) -> Prepared:
    if spec.name == "projection":
        # The simulator leaves lost B-scans at 0; the host fills them before the network.
        image = fill_lost_rows(sample.projection, sample.truth.get("lost_bscans", []))
        labels = sample.needle_mask
        rows = image.shape[0]
    else:
        image, labels = sample.bscan, sample.bscan_labels
        rows = min(image.shape[0], 2 * spec.input_height_px)
    cols = min(image.shape[1], 2 * spec.input_width_px)
    mid = resize_axes(image, cols, rows)
    return Prepared(mid, labels_to_network(labels, spec))


def network_pair(prepared: Prepared, spec: NetSpec, rng: np.random.Generator | None):
    """(input (H, W) float32, labels (H, W) int64) for `spec`, augmented when rng is given.
    Flips commute with the area resize, so labels at network resolution flip with the image."""
    image, labels = prepared.image, prepared.labels
    if rng is not None:
        if spec.name == "projection":
            image, labels = augment_projection(image, labels, rng)
        else:
            image, labels = augment_bscan(image, labels, rng)
    return preprocess(image, spec), np.ascontiguousarray(labels)


__all__ = ["Sample", "Prepared", "iter_samples", "load_samples", "is_validation", "prepare", "network_pair", "preprocess",
           "standardise", "resize_axes"]
