"""Frames as network inputs: each modality preprocessed as its pre-trained nets saw it,
resized to the profile's input size, held in memory for a whole approach.

Two normalisations (`data.normalise`, set by the profile):
- ``caffe``: the Caffe NYUDv2 FCN nets' preprocessing (docs/facts.md §4), for the paper profile and
  its NYUDv2 weights. colour: BGR, 0..255 minus the NYUDv2 colour mean; hha: the PNG's
  channels reversed (angle, height, disparity, as Caffe's loader reads them) minus the HHA
  mean; d: log(depth in mm) minus 7.844. The three modalities then differ in scale by ~100x.
- ``unit``: the same, each modality divided by its spread (`SPREAD`) so every network input
  has a standard deviation of about 1; what the twin-pretrained nets of the cpu and smoke
  profiles (`trip_exp.pretraining.pretrain`) are trained and fine-tuned on.
Missing depth is 0 (the mean) in both. Labels are kept at full size for scoring.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from .layout import Frame

COLOUR_MEAN_BGR = np.array([116.190, 97.203, 92.318], np.float32)
HHA_MEAN = np.array([132.431, 94.076, 118.477], np.float32)  # angle, height, disparity
LOG_DEPTH_MEAN = 7.844  # of log(depth in mm)
# Standard deviation of each modality's Caffe-preprocessed values (all channels together),
# rounded, measured on the twin (`tests/test_dataset.py` checks the result stays near 1).
SPREAD = {"rgb": 40.0, "hha": 60.0, "d": 0.25}
NORMALISATIONS = ("caffe", "unit")


@dataclass
class Sample:
    """One frame ready for a net: `inputs` per stream (C x h x w) and `target` at the input
    size; `labels`, `objects` and `depth_valid` at the frame's own size for scoring."""

    key: tuple[str, str]  # (sequence, frame index)
    stem: str  # colour file stem, names the saved prediction
    inputs: list[torch.Tensor]
    target: torch.Tensor  # long h x w, 1 = trip
    labels: np.ndarray  # uint8 H x W
    objects: np.ndarray | list  # bool N x H x W masks, or flat pixel indices per object
    depth_valid: np.ndarray  # bool H x W

    @property
    def shape(self) -> tuple[int, int]:
        return self.labels.shape


def _resize(image: np.ndarray, size: tuple[int, int], nearest: bool = False) -> np.ndarray:
    h, w = size
    if image.shape[:2] == (h, w):
        return image
    interp = cv2.INTER_NEAREST if nearest else cv2.INTER_AREA
    return cv2.resize(image, (w, h), interpolation=interp)


def network_input(modality: str, image: np.ndarray, size, normalise: str = "caffe"):
    """One stream's input, float32 C x h x w. ``image``: colour RGB uint8, HHA RGB uint8
    (disparity, height, angle, as read from the PNG) or depth in metres (0 = no reading)."""
    if normalise not in NORMALISATIONS:
        raise ValueError(f"data.normalise must be one of {NORMALISATIONS}, not {normalise!r}")
    if modality == "rgb":
        x = _resize(image, size)[..., ::-1].astype(np.float32) - COLOUR_MEAN_BGR
    elif modality == "hha":
        x = _resize(image, size)[..., ::-1].astype(np.float32) - HHA_MEAN
    elif modality == "d":
        depth = _resize(image, size, nearest=True)  # no blending across holes
        x = np.zeros(depth.shape, np.float32)
        valid = depth > 0
        x[valid] = np.log(depth[valid] * 1000.0) - LOG_DEPTH_MEAN
        x = x[..., None]
    else:
        raise ValueError(f"unknown modality {modality!r}; choose from rgb, d, hha")
    if normalise == "unit":
        x = x / np.float32(SPREAD[modality])
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))


def modality_image(frame: Frame, modality: str, hha_folder: str) -> np.ndarray:
    if modality == "rgb":
        return frame.colour
    if modality == "hha":
        return frame.hha[hha_folder]
    if modality == "d":
        return frame.depth
    raise ValueError(f"unknown modality {modality!r}; choose from rgb, d, hha")


def make_sample(
    frame: Frame, modalities: list[str], size, hha_folder: str = "HHA_2", normalise="caffe"
) -> Sample:
    return Sample(
        key=(frame.files.sequence, frame.files.index),
        stem=frame.files.stem,
        inputs=[
            network_input(m, modality_image(frame, m, hha_folder), size, normalise)
            for m in modalities
        ],
        target=torch.from_numpy(_resize(frame.labels, size, nearest=True).astype(np.int64)),
        labels=frame.labels,
        objects=frame.objects,
        depth_valid=frame.depth > 0,
    )


def stream_modalities(streams: int, modality: str) -> list[str]:
    """What each input stream reads: the modality alone for a one-stream approach
    (`Approach.streams`), colour then the modality for a fusion."""
    return [modality] if streams == 1 else ["rgb", modality]


def make_samples(
    frames: Iterable[Frame],
    modalities: list[str],
    size,
    hha_folder: str = "HHA_2",
    normalise: str = "caffe",
) -> dict[tuple[str, str], Sample]:
    return {
        (f.files.sequence, f.files.index): make_sample(f, modalities, size, hha_folder, normalise)
        for f in frames
    }
