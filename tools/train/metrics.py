"""Metrics of the evaluation (evaluate.py): Dice, needle line fit and tip, layer boundaries.

Boundaries and tips are read from probability maps at network resolution and mapped to input pixels
with the host's convention (SegmentationOutput::InputFromNetwork: pixel centres at integers,
x_in = (u + 0.5) * scale_x - 0.5)."""
from __future__ import annotations

import cv2
import numpy as np


def dice(pred: np.ndarray, truth: np.ndarray) -> float:
    denominator = pred.sum() + truth.sum()
    return float(2.0 * (pred & truth).sum() / denominator) if denominator else float("nan")


def input_from_network(u, v, scale_x: float, scale_y: float):
    return (np.asarray(u) + 0.5) * scale_x - 0.5, (np.asarray(v) + 0.5) * scale_y - 0.5


def needle_tip_um(probability: np.ndarray, scale_x: float, scale_y: float, spacing_x_um: float,
                  spacing_y_um: float, input_shape: tuple[int, int]):
    """Huber-robust 2-D line through the needle pixels (p > 0.5, at least the top 1 % as in the
    paper), tip = the extreme of the needle along the line at the end farther from the image border.
    Returns (tip_x_um, tip_y_um, theta) or None when no needle is found."""
    flat = probability.ravel()
    threshold = min(0.5, float(np.quantile(flat, 0.99)))
    rows, cols = np.nonzero(probability >= max(threshold, 0.05))
    if len(rows) < 5:
        return None
    x, y = input_from_network(cols, rows, scale_x, scale_y)
    points = np.stack([x * spacing_x_um, y * spacing_y_um], axis=1).astype(np.float32)
    vx, vy, x0, y0 = cv2.fitLine(points, cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
    t = (points[:, 0] - x0) * vx + (points[:, 1] - y0) * vy
    width_um = (input_shape[1] - 1) * spacing_x_um
    height_um = (input_shape[0] - 1) * spacing_y_um
    best = None
    for end in (np.quantile(t, 0.995), np.quantile(t, 0.005)):
        px, py = x0 + end * vx, y0 + end * vy
        border = min(px, width_um - px, py, height_um - py)
        if best is None or border > best[0]:
            best = (border, px, py)
    return best[1], best[2], float(np.arctan2(vx, vy))


def top_edge(probability: np.ndarray) -> np.ndarray:
    """Per column, the sub-pixel row (network pixel-centre coordinates) where p first rises through
    0.5 going down; NaN where it never does."""
    h, w = probability.shape
    out = np.full(w, np.nan)
    for c in range(w):
        above = np.nonzero(probability[:, c] > 0.5)[0]
        if len(above) == 0:
            continue
        r = above[0]
        if r == 0:
            out[c] = -0.5
            continue
        p0, p1 = probability[r - 1, c], probability[r, c]
        out[c] = r - 1 + (0.5 - p0) / max(p1 - p0, 1e-6)
    return out


def bottom_edge(probability: np.ndarray) -> np.ndarray:
    """Per column, the sub-pixel row where p last falls through 0.5 going down; NaN where absent."""
    flipped = top_edge(probability[::-1])
    return probability.shape[0] - 1 - flipped


def truth_edges(labels: np.ndarray, cls: int, network_width: int, top: bool) -> np.ndarray:
    """Per network column, the mean over its input columns of the class's top (first row - 0.5) or
    bottom (last row + 0.5) edge in input pixel-centre coordinates; NaN where the class is missing
    from any of those columns."""
    h, w = labels.shape
    present = labels == cls
    has = present.any(axis=0)
    first = np.where(has, present.argmax(axis=0), -1).astype(float) - 0.5
    last = np.where(has, h - 1 - present[::-1].argmax(axis=0), -1).astype(float) + 0.5
    edge = np.where(has, first if top else last, np.nan)
    bounds = np.linspace(0, w, network_width + 1)
    out = np.full(network_width, np.nan)
    for u in range(network_width):
        block = edge[int(round(bounds[u])):max(int(round(bounds[u + 1])), int(round(bounds[u])) + 1)]
        if len(block) and np.all(np.isfinite(block)):
            out[u] = block.mean()
    return out


def softmax(logits: np.ndarray) -> np.ndarray:
    e = np.exp(logits - logits.max(axis=0, keepdims=True))
    return e / e.sum(axis=0, keepdims=True)
