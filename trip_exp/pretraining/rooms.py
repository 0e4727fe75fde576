"""The pretraining's frames: rooms of the twin with random surfaces, each pixel labelled with
its surface class (floor, wall, ceiling, object), as network inputs of one modality."""

from __future__ import annotations

import numpy as np
import torch

from trip_exp.data import twin
from trip_exp.data.dataset import Sample, network_input
from trip_exp.data.hha import encode_variants, fill_depth, kinect2_matrix
from trip_exp.data.layout import depth_from_units

CLASSES = (
    "floor",
    "wall",
    "ceiling",
    "pillar",
    "pallet",
    "plank",
    "pipe",
    "paper_roll",
    "bucket",
    "cable",
    "hose",
    "ladder",
    "trestle",
)
_ROOM_SURFACE = {0: 0, 1: 2, 2: 1}  # scene material index (floor, ceiling, walls) -> class
_ROOM_STREAM = 7  # seeds [seed, 7, room, ...] are not used by the twin's four floors


def random_style(rng: np.random.Generator) -> twin.FloorStyle:
    """A room of its own look: tones, light, size, clutter and object mix drawn at random."""

    def tone(lo, hi):
        g = rng.uniform(lo, hi)
        return tuple(float(c) for c in np.clip(g + rng.normal(0, 0.05, 3), 0.05, 0.95))

    return twin.FloorStyle(
        floor=tone(0.3, 0.6),
        wall=tone(0.45, 0.9),
        ceiling=tone(0.5, 0.85),
        light=tuple(float(c) for c in rng.uniform(0.8, 1.0, 3)),
        brightness=float(rng.uniform(0.75, 1.25)),
        ambient=float(rng.uniform(0.15, 0.32)),
        size=(float(rng.uniform(14, 24)), float(rng.uniform(12, 20))),
        pillar_spacing=float(rng.uniform(5.0, 8.0)),
        clutter=float(rng.uniform(0.15, 0.3)),
        weights={k: w * float(rng.uniform(0.5, 2.0)) for k, w in twin.floors._BASE_WEIGHTS.items()},
        floor_lines=bool(rng.random() < 0.4),
        wall_texture=int(rng.choice([twin.CONCRETE, twin.PLASTER])),
    )


def class_map(scene: twin.Scene, r: twin.Render) -> np.ndarray:
    """uint8 class of every pixel: room surfaces by material, objects by kind."""
    out = np.zeros(r.object_id.shape, np.uint8)
    room = r.object_id < 0
    for material, cls in _ROOM_SURFACE.items():
        out[room & (r.material == material)] = cls
    index = {k: i for i, k in enumerate(CLASSES)}
    for i in np.unique(r.object_id[~room]):
        out[r.object_id == i] = index[scene.objects[i].kind]
    return out


# Rooms already rendered in this process, by what they are: a launcher worker that pretrains
# several nets (dvc.yaml's pretrain stage) renders them once, about 30 s each at the cpu
# profile. Rendering is deterministic, so the frames are the same bytes either way.
_RENDERED: dict[tuple[int, ...], list[dict]] = {}


def render_rooms(
    seed: int, rooms: int, frames: int, height: int, width: int, first: int = 0, show=False
):
    """Frames of `rooms` random rooms: dicts with colour, depth (m), hha (as HHA_2), classes.
    Rendered once per process (the list is shared: read it, do not change it)."""
    key = (seed, rooms, frames, height, width, first)
    if key not in _RENDERED:
        _RENDERED[key] = _render_rooms(*key, show=show)
    return _RENDERED[key]


def _render_rooms(seed, rooms, frames, height, width, first, show):
    from trip_exp.progress import bar

    K = kinect2_matrix(height, width)
    out = []
    for room in bar(range(first, first + rooms), desc="rendering rooms", unit="room", show=show):
        rng = np.random.default_rng([seed, _ROOM_STREAM, room])
        scene = twin.build_floor(random_style(rng), rng)
        for k in range(frames):
            frng = np.random.default_rng([seed, _ROOM_STREAM, room, 1, k])
            cam = twin.camera_for_frame(scene, frng, height, width)
            r = twin.render(scene, cam)
            colour = twin.shade(scene, cam, r, frng)
            # Depth as the twin writes and reads it: whole millimetres.
            units = np.round(twin.sense_depth(scene, r, frng) / twin.DEPTH_UNIT_M)
            depth = depth_from_units(units.astype(np.uint16), twin.DEPTH_UNIT_M)
            (hha,) = encode_variants(fill_depth(depth), K, depth, [twin.PAPER_FLOOR_LIMIT_M])
            out.append(
                {"colour": colour, "depth": depth, "hha": hha, "classes": class_map(scene, r)}
            )
    return out


def samples_of(frames: list[dict], modality: str, size, normalise: str) -> list[Sample]:
    """Training samples whose target is the class map at the input size."""
    import cv2

    image = {"rgb": "colour", "hha": "hha", "d": "depth"}[modality]
    samples = []
    for i, f in enumerate(frames):
        h, w = size
        target = cv2.resize(f["classes"], (w, h), interpolation=cv2.INTER_NEAREST)
        samples.append(
            Sample(
                key=("rooms", str(i)),
                stem=f"room_frame_{i}",
                inputs=[network_input(modality, f[image], size, normalise)],
                target=torch.from_numpy(target.astype(np.int64)),
                labels=f["classes"],
                objects=[],
                depth_valid=f["depth"] > 0,
            )
        )
    return samples


# --- what a pretrained net depends on --------------------------------------------------------
