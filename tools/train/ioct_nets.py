"""The two segmentation networks (issue 4): small U-Nets sized for 2 CPU cores.

Both networks share one architecture family, `SmallUNet`: a U-Net (Ronneberger et al. 2015) whose
decoder adds the upsampled coarse features to the skip connection (as LinkNet, Chaurasia and
Culurciello 2017) instead of concatenating them, so the full-resolution level costs one 8-channel
convolution each way. Convolutions are 3x3 + BatchNorm + ReLU (BatchNorm folds into the convolution
at export), optionally depthwise-separable below full resolution; upsampling is nearest-neighbour
(exact in OpenCV DNN and libtorch). The graph returns logits; the softmax over classes runs in the
host's postprocessing (host/src/segmenter_model.cc) for both engines, and in `probabilities()` here.
`NetSpec` holds what inference must reproduce: input size, class count, preprocessing.
"""
from __future__ import annotations

import dataclasses
import json

import torch
from torch import nn

STD_FLOOR = 1e-3  # standard deviation floor of the per-image standardisation (see sidecar())


@dataclasses.dataclass(frozen=True)
class NetSpec:
    name: str
    input_width_px: int
    input_height_px: int
    class_names: tuple[str, ...]
    channels: tuple[int, ...]  # per level, full resolution first
    separable: bool = False   # depthwise-separable convolutions below full resolution

    @property
    def class_count(self) -> int:
        return len(self.class_names)

    def sidecar(self) -> dict:
        """The JSON the C++ segmenters read beside the model (host/models/NAME.json)."""
        return {
            "name": self.name,
            "input_width_px": self.input_width_px,
            "input_height_px": self.input_height_px,
            "class_names": list(self.class_names),
            "resize": "area_when_shrinking_linear_when_growing",
            "normalisation": "per_image_standardisation",
            "std_floor": STD_FLOOR,
            "output": "logits",
            "channels": list(self.channels),
            "separable": self.separable,
        }


PROJECTION = NetSpec("projection", 128, 128, ("background", "needle"), (8, 16, 32, 48))
BSCAN = NetSpec("bscan", 64, 256, ("background", "needle", "ilm", "rpe"), (8, 16, 32, 48))
SPECS = {"projection": PROJECTION, "bscan": BSCAN}


def conv_bn_relu(c_in: int, c_out: int, separable: bool = False) -> nn.Sequential:
    if separable and c_in > 1:
        return nn.Sequential(nn.Conv2d(c_in, c_in, 3, padding=1, groups=c_in, bias=False),
                             nn.Conv2d(c_in, c_out, 1, bias=False), nn.BatchNorm2d(c_out),
                             nn.ReLU(inplace=True))
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out),
                         nn.ReLU(inplace=True))


class SmallUNet(nn.Module):
    """Input (N, 1, H, W) standardised image; output logits (N, C, H, W).
    H and W must be divisible by 2**(levels-1)."""

    def __init__(self, class_count: int, channels: tuple[int, ...], separable: bool = False):
        super().__init__()
        self.enc = nn.ModuleList()
        c_prev = 1
        for level, c in enumerate(channels):
            sep = separable and level > 0
            convs = [conv_bn_relu(c_prev, c, sep)] + ([conv_bn_relu(c, c, sep)] if level > 0 else [])
            self.enc.append(nn.Sequential(*convs))
            c_prev = c
        self.pool = nn.MaxPool2d(2)
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.lateral = nn.ModuleList()  # 1x1 at the coarse level: c_coarse -> c_skip
        self.dec = nn.ModuleList()
        for level in reversed(range(len(channels) - 1)):
            c_skip = channels[level]
            self.lateral.append(nn.Conv2d(c_prev, c_skip, 1))
            self.dec.append(conv_bn_relu(c_skip, c_skip, separable and level > 0))
            c_prev = c_skip
        self.head = nn.Conv2d(c_prev, class_count, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for level, block in enumerate(self.enc):
            if level > 0:
                x = self.pool(x)
            x = block(x)
            skips.append(x)
        skips.pop()
        for lateral, block in zip(self.lateral, self.dec):
            x = block(self.up(lateral(x)) + skips.pop())
        return self.head(x)


def probabilities(logits: torch.Tensor) -> torch.Tensor:
    return torch.softmax(logits, dim=1)


def build(spec: NetSpec) -> SmallUNet:
    return SmallUNet(spec.class_count, spec.channels, spec.separable)


def parameter_count(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


def spec_from_json(text: str) -> NetSpec:
    d = json.loads(text)
    return NetSpec(d["name"], d["input_width_px"], d["input_height_px"], tuple(d["class_names"]),
                   tuple(d["channels"]), bool(d.get("separable", False)))
