"""What the Kinect 2 sees: textured, lit colour; depth with range limits, noise, holes and a
coarser grid; and the labels (objects under 0.5 m above the ground, visible pixels only)."""

from __future__ import annotations

import cv2
import numpy as np

from . import exact
from .raycast import Render
from .scene import (
    CONCRETE,
    DEPTH_SENSOR_SCALE,
    KINECT_RANGE_M,
    METAL,
    PLASTER,
    RUBBER,
    WOOD,
    Camera,
    Scene,
)

# --- appearance ----------------------------------------------------------------------------------


def _noise_tiles(rng, size: int = 256) -> np.ndarray:
    """Smooth tileable value noise at four scales, each roughly zero-mean, unit-ish range."""
    tiles = []
    for cells in (4, 16, 64, 256):
        grid = rng.standard_normal((cells, cells)).astype(np.float32)
        reps = np.tile(grid, (2, 2))
        big = exact.resize_cubic(reps, 2 * size, 2 * size)
        tiles.append(big[size // 2 : size // 2 + size, size // 2 : size // 2 + size])
    t = np.stack(tiles)
    return (t / np.abs(t).max(axis=(1, 2), keepdims=True)).astype(np.float32)


def _sample(tiles, octave: int, u, v, per_metre: float):
    size = tiles.shape[-1]
    iu = (np.floor(u * per_metre).astype(np.int64)) % size
    iv = (np.floor(v * per_metre).astype(np.int64)) % size
    return tiles[octave][iv, iu]


def _texture(kind: int, tiles, u, v):
    """Brightness modulation of a surface at surface coordinates (u, v) in metres."""
    if kind == CONCRETE:
        return 1 + 0.10 * _sample(tiles, 3, u, v, 60) + 0.10 * _sample(tiles, 1, u, v, 12)
    if kind == WOOD:
        phase = 2 * np.pi * (v.astype(np.float64) * 25 + 1.5 * _sample(tiles, 2, u, v, 20))
        grain = exact.sin(phase).astype(np.float32)
        return 1 + 0.10 * grain + 0.06 * _sample(tiles, 3, u, v, 90)
    if kind == METAL:
        return 1 + 0.05 * _sample(tiles, 3, u * 0.05, v, 300)
    if kind == PLASTER:
        return 1 + 0.05 * _sample(tiles, 2, u, v, 30)
    if kind == RUBBER:
        return 1 + 0.06 * _sample(tiles, 3, u, v, 120)
    return 1 + 0.03 * _sample(tiles, 2, u, v, 40)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / (np.sqrt(exact.dot(v, v))[..., None] + 1e-9)


def shade(scene: Scene, cam: Camera, r: Render, rng) -> np.ndarray:
    """Colour image (uint8 RGB): textured albedo lit by the floor's lamps, with sensor noise."""
    mats = scene.materials
    albedo = np.array([m.albedo for m in mats], np.float32)[r.material]
    tex = np.ones(r.material.shape, np.float32)
    kinds = np.array([m.texture for m in mats])[r.material]
    for kind in np.unique(kinds):
        sel = kinds == kind
        tex[sel] = _texture(int(kind), scene.noise_tiles, r.uv[sel, 0], r.uv[sel, 1])
    albedo = albedo * tex[..., None]
    if scene.floor_lines is not None:
        spacing, paint = scene.floor_lines
        on_floor = (r.material == 0) & (np.abs(((r.point[..., 0] + 1.0) % spacing) - 0.05) < 0.05)
        albedo[on_floor] = paint
    n = r.normal.astype(np.float32)
    point = r.point.astype(np.float32)
    light = np.full(albedo.shape, scene.ambient, np.float32)
    specular = np.array([m.specular for m in mats], np.float32)[r.material]
    view = _unit(cam.position.astype(np.float32) - point)
    # The five nearest lamps; further ones add little beyond the ambient term. Highlights only
    # from the nearest, where they are visible at all.
    near = sorted(scene.lights, key=lambda lamp: np.linalg.norm(lamp.position - cam.position))[:5]
    for k, lamp in enumerate(near):
        to_l = lamp.position.astype(np.float32) - point
        dist2 = exact.dot(to_l, to_l)
        to_l /= np.sqrt(dist2)[..., None]
        gain = np.clip(exact.dot(n, to_l), 0, None)
        if k == 0 and specular.any():
            halfway = _unit(to_l + view)
            gain += specular * exact.power_40(np.clip(exact.dot(n, halfway), 0, None))
        gain *= np.float32(lamp.power) / (1.0 + dist2)
        light += gain[..., None] * lamp.colour.astype(np.float32)
    img = albedo * light
    H, W = r.material.shape
    yy, xx = np.mgrid[0:H, 0:W]
    vignette = 1 - 0.35 * (((xx - W / 2) / W) ** 2 + ((yy - H / 2) / H) ** 2) * 2
    noise = rng.standard_normal(img.shape, dtype=np.float32) * np.float32(0.012)
    img = img * vignette[..., None].astype(np.float32) + noise
    return exact.encode_8bit(img)


def depth_noise_sigma(z):
    """Axial depth noise (m) growing with the square of distance (Nguyen et al. 2012's model)."""
    return 0.0012 + 0.0019 * (z - 0.4) ** 2


def sense_depth(scene: Scene, r: Render, rng) -> np.ndarray:
    """What a Kinect 2 returns for the true depth: metres, 0 = no reading."""
    H, W = r.depth.shape
    h, w = max(2, round(H * DEPTH_SENSOR_SCALE)), max(2, round(W * DEPTH_SENSOR_SCALE))
    true = np.where(np.isfinite(r.depth), r.depth, 20.0).astype(np.float32)
    z = cv2.resize(true, (w, h), interpolation=cv2.INTER_AREA)
    refl_of = np.array([m.reflectivity for m in scene.materials], np.float32)
    refl = cv2.resize(refl_of[r.material], (w, h), interpolation=cv2.INTER_AREA)
    edge = cv2.dilate(z, np.ones((3, 3))) - cv2.erode(z, np.ones((3, 3))) > 0.05 * z * max(
        1.0, 384 / w
    )
    blobs = exact.gaussian_blur(
        rng.standard_normal((h, w)).astype(np.float32), max(0.6, 2.5 * w / 384)
    )
    drop = (
        (edge & (rng.random((h, w)) < 0.6))
        | (rng.random((h, w)) > refl)
        | (blobs > 2.2 * blobs.std())
        | (rng.random((h, w)) < 0.003)
    )
    z = z + rng.standard_normal((h, w)).astype(np.float32) * depth_noise_sigma(z)
    lo, hi = KINECT_RANGE_M
    z = np.where(drop | (z < lo) | (z > hi), 0.0, z).astype(np.float32)
    return cv2.resize(z, (W, H), interpolation=cv2.INTER_NEAREST)


def label(scene: Scene, r: Render) -> tuple[np.ndarray, list[np.ndarray], list[str]]:
    """Binary labels and one mask per visible hazard (its visible pixels only)."""
    H, W = r.object_id.shape
    min_pixels = max(3, round(20 * H * W / (540 * 960)))
    masks, kinds = [], []
    for i in np.unique(r.object_id[r.object_id >= 0]):
        obj = scene.objects[i]
        if not obj.hazard:
            continue
        mask = r.object_id == i
        if mask.sum() >= min_pixels:
            masks.append(mask)
            kinds.append(obj.kind)
    labels = np.zeros((H, W), np.uint8)
    for m in masks:
        labels[m] = 1
    return labels, masks, kinds
