"""Frames as network inputs: each modality preprocessed as the Caffe NYUDv2 FCN nets expect
(FACTS §4), resized to the profile's input size, held in memory for a whole approach.

colour: BGR, 0..255 minus the NYUDv2 colour mean. hha: the PNG's channels reversed (angle,
height, disparity, as Caffe's loader reads them) minus the HHA mean. d: log(depth in mm)
minus 7.844, 0 where there is no reading. Labels are kept at full size for scoring.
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


def modality_input(
    frame: Frame, modality: str, size: tuple[int, int], hha_folder: str, scale: float = 1.0
):
    """One stream's input, float32 C x h x w, multiplied by `scale` (1 for Caffe weights)."""
    if modality == "rgb":
        x = _resize(frame.colour, size)[..., ::-1].astype(np.float32) - COLOUR_MEAN_BGR
    elif modality == "hha":
        x = _resize(frame.hha[hha_folder], size)[..., ::-1].astype(np.float32) - HHA_MEAN
    elif modality == "d":
        depth = _resize(frame.depth, size, nearest=True)  # no blending across holes
        x = np.zeros(depth.shape, np.float32)
        valid = depth > 0
        x[valid] = np.log(depth[valid] * 1000.0) - LOG_DEPTH_MEAN
        x = x[..., None]
    else:
        raise ValueError(f"unknown modality {modality!r}; choose from rgb, d, hha")
    if scale != 1.0:
        x = x * np.float32(scale)
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))


def make_sample(
    frame: Frame, modalities: list[str], size, hha_folder: str = "HHA_2", scale: float = 1.0
) -> Sample:
    return Sample(
        key=(frame.files.sequence, frame.files.index),
        stem=frame.files.stem,
        inputs=[modality_input(frame, m, size, hha_folder, scale) for m in modalities],
        target=torch.from_numpy(_resize(frame.labels, size, nearest=True).astype(np.int64)),
        labels=frame.labels,
        objects=frame.objects,
        depth_valid=frame.depth > 0,
    )


def stream_modalities(fusion: str, modality: str) -> list[str]:
    """Colour first for every fusion; the modality alone without one."""
    return [modality] if fusion == "none" else ["rgb", modality]


def make_samples(
    frames: Iterable[Frame],
    modalities: list[str],
    size,
    hha_folder: str = "HHA_2",
    scale: float = 1.0,
) -> dict[tuple[str, str], Sample]:
    return {
        (f.files.sequence, f.files.index): make_sample(f, modalities, size, hha_folder, scale)
        for f in frames
    }
