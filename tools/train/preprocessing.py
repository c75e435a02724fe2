"""Preprocessing exactly as the host does it (host/src/segmenter_model.cc, SegmenterPreprocessor):
resize with area averaging along an axis that shrinks and linear interpolation along one that grows
(one INTER_AREA call when no axis grows, else each axis separately, x first), then per-image standardisation (x - mean) / max(std, STD_FLOOR) with
population statistics. Inputs are float32 images in [0, 1] (u8 / 255)."""
from __future__ import annotations

import cv2
import numpy as np

from ioct_nets import STD_FLOOR, NetSpec


def resize_axes(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """Area averaging when an axis shrinks, linear when it grows. When no axis grows, one INTER_AREA
    resize (OpenCV's fast path for integer factors); otherwise x first, then y."""
    rows, cols = image.shape[:2]
    if width <= cols and height <= rows:
        if (width, height) == (cols, rows):
            return image.copy()
        return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    if cols != width:
        image = cv2.resize(image, (width, rows),
                           interpolation=cv2.INTER_AREA if width < cols else cv2.INTER_LINEAR)
    if rows != height:
        image = cv2.resize(image, (width, height),
                           interpolation=cv2.INTER_AREA if height < rows else cv2.INTER_LINEAR)
    return image


def standardise(image: np.ndarray) -> np.ndarray:
    mean = float(image.astype(np.float64).mean())
    std = float(image.astype(np.float64).std())
    return ((image - mean) / max(std, STD_FLOOR)).astype(np.float32)


def preprocess(image01: np.ndarray, spec: NetSpec) -> np.ndarray:
    """float32 [0, 1] image of any size -> standardised network input (H, W) float32."""
    image01 = np.ascontiguousarray(image01, dtype=np.float32)
    return standardise(resize_axes(image01, spec.input_width_px, spec.input_height_px))


# Class weights that keep thin structures when labels shrink to network resolution: a network pixel
# takes the class with the largest weighted area fraction. The ILM band (3 px at 1024 rows, under one
# network row at 256) wins from a quarter of the pixel on; needle and RPE from a third.
LABEL_PRIORITY = {2: (1.0, 1.0), 4: (1.0, 2.0, 3.01, 2.0)}


def labels_to_network(labels: np.ndarray, spec: NetSpec) -> np.ndarray:
    """Full-resolution uint8 label image -> int64 labels at network resolution."""
    weights = LABEL_PRIORITY[spec.class_count]
    best = None
    scores = []
    for c in range(spec.class_count):
        fraction = resize_axes((labels == c).astype(np.float32), spec.input_width_px,
                               spec.input_height_px)
        scores.append(fraction * weights[c])
    best = np.argmax(np.stack(scores), axis=0)
    return best.astype(np.int64)
