"""The four floors: their palettes, textures and object mixes, a floor's room laid out once,
and the tripod's camera for each frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..hha import kinect2_matrix
from .objects import _at, bucket, cable, ladder, pallets, paper_roll, pillar, pipe, plank, trestle
from .scene import (
    CONCRETE,
    METAL,
    PLASTER,
    PLASTIC,
    RUBBER,
    WOOD,
    Camera,
    Light,
    Material,
    Scene,
    SceneObject,
    look,
    rot_y,
)
from .sensor import _noise_tiles

# --- floors -------------------------------------------------------------------------------------

# The same palettes on every floor, so colour alone does not tell a hazard from a non-hazard.
PALETTES = {
    "pallet": [(0.55, 0.40, 0.24), (0.42, 0.30, 0.18), (0.62, 0.52, 0.36)],
    "plank": [(0.66, 0.52, 0.33), (0.50, 0.38, 0.22)],
    "pipe": [(0.80, 0.80, 0.78), (0.35, 0.36, 0.38), (0.85, 0.42, 0.10), (0.10, 0.10, 0.11)],
    "paper_roll": [(0.62, 0.50, 0.36), (0.85, 0.83, 0.78)],
    "bucket": [(0.90, 0.88, 0.85), (0.12, 0.12, 0.13), (0.82, 0.30, 0.08), (0.20, 0.35, 0.70)],
    "cable": [(0.08, 0.08, 0.08), (0.85, 0.45, 0.05), (0.15, 0.25, 0.65), (0.85, 0.80, 0.10)],
    "hose": [(0.10, 0.30, 0.12), (0.08, 0.08, 0.08), (0.80, 0.20, 0.10)],
    "ladder": [(0.75, 0.76, 0.78), (0.90, 0.75, 0.10), (0.85, 0.35, 0.08)],
    "trestle": [(0.60, 0.60, 0.62), (0.30, 0.45, 0.75)],
}
TEXTURES = {
    "pallet": WOOD,
    "plank": WOOD,
    "pipe": PLASTIC,
    "paper_roll": PLASTER,
    "bucket": PLASTIC,
    "cable": RUBBER,
    "hose": RUBBER,
    "ladder": METAL,
    "trestle": METAL,
}


@dataclass(frozen=True)
class FloorStyle:
    floor: tuple[float, float, float]
    wall: tuple[float, float, float]
    ceiling: tuple[float, float, float]
    light: tuple[float, float, float]
    brightness: float
    ambient: float
    size: tuple[float, float]  # room x, z extent in metres
    pillar_spacing: float
    clutter: float  # objects per square metre
    weights: dict[str, float]  # relative frequency of each placement kind
    floor_lines: bool = False
    wall_texture: int = CONCRETE


_BASE_WEIGHTS = {
    "pallets": 3,
    "plank": 2,
    "pipe": 2,
    "paper_roll": 1.5,
    "bucket": 2,
    "cable": 2.5,
    "hose": 1.5,
    "ladder": 1.5,
    "trestle": 1.2,
}
FLOORS = {
    "groundfloorCarPark": FloorStyle(
        floor=(0.36, 0.36, 0.35),
        wall=(0.50, 0.50, 0.48),
        ceiling=(0.55, 0.55, 0.53),
        light=(1.0, 0.82, 0.55),
        brightness=0.8,
        ambient=0.18,
        size=(26, 20),
        pillar_spacing=7.5,
        clutter=0.16,
        weights={**_BASE_WEIGHTS, "pallets": 5, "pipe": 3},
        floor_lines=True,
    ),
    "2ndFloorCarPark": FloorStyle(
        floor=(0.52, 0.52, 0.50),
        wall=(0.60, 0.60, 0.60),
        ceiling=(0.62, 0.62, 0.62),
        light=(0.85, 0.92, 1.0),
        brightness=1.05,
        ambient=0.22,
        size=(26, 20),
        pillar_spacing=7.5,
        clutter=0.18,
        weights={**_BASE_WEIGHTS, "plank": 4, "hose": 3},
        floor_lines=True,
    ),
    "4thFloorApartments": FloorStyle(
        floor=(0.47, 0.43, 0.38),
        wall=(0.86, 0.83, 0.76),
        ceiling=(0.80, 0.80, 0.78),
        light=(1.0, 0.98, 0.94),
        brightness=1.2,
        ambient=0.30,
        size=(22, 18),
        pillar_spacing=6.0,
        clutter=0.26,
        weights={**_BASE_WEIGHTS, "paper_roll": 4, "ladder": 3, "trestle": 2.5},
        wall_texture=PLASTER,
    ),
    "7thFloorApartments": FloorStyle(
        floor=(0.50, 0.38, 0.30),
        wall=(0.78, 0.76, 0.72),
        ceiling=(0.75, 0.74, 0.72),
        light=(1.0, 0.88, 0.72),
        brightness=0.95,
        ambient=0.25,
        size=(22, 18),
        pillar_spacing=6.0,
        clutter=0.22,
        weights={**_BASE_WEIGHTS, "ladder": 3.5, "pipe": 3.5, "bucket": 3},
        wall_texture=PLASTER,
    ),
}


def floor_style(sequence: str) -> FloorStyle:
    return next(style for key, style in FLOORS.items() if sequence.endswith(key))


def build_floor(style: FloorStyle, rng: np.random.Generator) -> Scene:
    """Lay out one floor: room, pillar grid, lights and clutter (hazards and non-hazards)."""
    sx, sz = style.size
    ceiling = 2.8
    scene = Scene(
        room=(0.0, sx, 0.0, sz, ceiling),
        materials=[
            Material(style.floor, CONCRETE),
            Material(style.ceiling, CONCRETE),
            Material(style.wall, style.wall_texture),
        ],
        objects=[],
        lights=[],
        ambient=style.ambient,
        floor_lines=(2.5, (0.85, 0.75, 0.15)) if style.floor_lines else None,
        noise_tiles=_noise_tiles(rng),
    )
    pillar_mat = scene.add_material(Material(tuple(0.95 * c for c in style.wall), CONCRETE))
    occupied: list[tuple[float, float, float]] = []
    for px in np.arange(style.pillar_spacing, sx - 1, style.pillar_spacing):
        for pz in np.arange(style.pillar_spacing, sz - 1, style.pillar_spacing):
            scene.objects.append(pillar(px, pz, ceiling, pillar_mat))
            occupied.append((px, pz, 0.5))
    for lx in np.arange(4.0, sx, 6.0):
        for lz in np.arange(4.0, sz, 6.0):
            power = style.brightness * rng.uniform(7, 11)
            scene.lights.append(
                Light(np.array([lx, ceiling - 0.1, lz]), np.array(style.light), power)
            )
    kinds = list(style.weights)
    prob = np.array([style.weights[k] for k in kinds], float)
    prob /= prob.sum()
    materials: dict[tuple, int] = {}
    for _ in range(int(style.clutter * sx * sz)):
        kind = kinds[rng.choice(len(kinds), p=prob)]
        x, z = rng.uniform(0.6, sx - 0.6), rng.uniform(0.6, sz - 0.6)
        radius = 1.3 if kind in ("ladder", "cable", "hose", "trestle") else 0.8
        if any((x - ox) ** 2 + (z - oz) ** 2 < (radius + r) ** 2 for ox, oz, r in occupied):
            continue
        occupied.append((x, z, radius))
        scene.objects += _place(kind, x, z, rng.uniform(0, 2 * np.pi), rng, scene, materials)
    return scene


def _material_for(kind: str, rng, scene: Scene, cache: dict) -> int:
    palette = PALETTES["cable" if kind == "cable" else kind]
    albedo = palette[rng.integers(len(palette))]
    key = (kind, albedo)
    if key not in cache:
        dark = float(np.mean(albedo)) < 0.15
        shiny = kind in ("ladder", "trestle")
        reflectivity = 0.35 if dark else 0.55 if shiny else 1.0
        cache[key] = scene.add_material(
            Material(albedo, TEXTURES[kind], reflectivity, 0.6 if shiny else 0.05)
        )
    return cache[key]


def _place(kind, x, z, yaw, rng, scene, cache) -> list[SceneObject]:
    mat = _material_for("pallet" if kind == "pallets" else kind, rng, scene, cache)
    if kind == "pallets":
        return [pallets(x, z, yaw, 0.0, mat, count=int(rng.choice([1, 1, 1, 2, 3, 4, 5])))]
    if kind == "plank":
        n = int(rng.integers(1, 4))
        return [
            plank(
                x + 0.22 * i * np.cos(yaw),
                z - 0.22 * i * np.sin(yaw),
                yaw,
                0.0,
                mat,
                length=rng.uniform(1.5, 3.6),
                width=rng.uniform(0.1, 0.25),
            )
            for i in range(n)
        ]
    if kind == "pipe":
        return [
            pipe(x, z, yaw, 0.0, mat, length=rng.uniform(1.0, 3.0), radius=rng.uniform(0.02, 0.08))
        ]
    if kind == "paper_roll":
        standing = rng.random() < 0.35
        return [
            paper_roll(
                x,
                z,
                yaw,
                0.0,
                mat,
                standing=standing,
                radius=rng.uniform(0.12, 0.22),
                length=rng.uniform(1.0, 1.4),
            )
        ]
    if kind == "bucket":
        return [
            bucket(
                x, z, yaw, 0.0, mat, radius=rng.uniform(0.12, 0.17), height=rng.uniform(0.28, 0.4)
            )
        ]
    if kind in ("cable", "hose"):
        r = rng.uniform(0.005, 0.011) if kind == "cable" else rng.uniform(0.013, 0.024)
        return [cable(x, z, yaw, 0.0, mat, rng, length=rng.uniform(1.5, 4.5), radius=r, kind=kind)]
    if kind == "ladder":
        pose = rng.choice(["lying", "lying", "leaning", "standing"])
        return [ladder(x, z, yaw, 0.0, mat, pose=str(pose), length=rng.uniform(1.8, 3.0))]
    return _trestle(x, z, yaw, mat, rng, scene, cache)


def _trestle(x, z, yaw, mat, rng, scene, cache) -> list[SceneObject]:
    """A trestle with things on its top: the same kinds, but not hazards up there."""
    height = rng.uniform(0.8, 0.95)
    objs = [trestle(x, z, yaw, 0.0, mat, height=height)]
    R = rot_y(yaw)
    for _ in range(int(rng.integers(0, 3))):
        top_kind = str(rng.choice(["pipe", "bucket", "cable", "plank"]))
        tx, _, tz = _at(x, z, R, rng.uniform(-0.15, 0.15), 0, rng.uniform(-0.6, 0.6))
        m = _material_for(top_kind, rng, scene, cache)
        if top_kind == "pipe":
            objs.append(
                pipe(
                    tx,
                    tz,
                    yaw,
                    height,
                    m,
                    length=rng.uniform(1.0, 1.8),
                    radius=rng.uniform(0.02, 0.06),
                )
            )
        elif top_kind == "bucket":
            objs.append(bucket(tx, tz, yaw, height, m))
        elif top_kind == "cable":
            objs.append(cable(tx, tz, yaw, height, m, rng, length=0.8, radius=0.008))
        else:
            objs.append(plank(tx, tz, yaw, height, m, length=1.6))
    return objs


def camera_for_frame(scene: Scene, rng, height: int, width: int) -> Camera:
    """A tripod pose on the traversal loop: ~1.8 m high, pitched down, small roll, panning."""
    x0, x1, z0, z1, _ = scene.room
    inset = 3.0
    for _ in range(100):
        side = rng.integers(4)
        s = rng.random()
        if side == 0:
            x, z, heading = x0 + inset + s * (x1 - x0 - 2 * inset), z0 + inset, np.pi / 2
        elif side == 1:
            x, z, heading = x1 - inset, z0 + inset + s * (z1 - z0 - 2 * inset), 0.0
        elif side == 2:
            x, z, heading = x1 - inset - s * (x1 - x0 - 2 * inset), z1 - inset, -np.pi / 2
        else:
            x, z, heading = x0 + inset, z1 - inset - s * (z1 - z0 - 2 * inset), np.pi
        x, z = x + rng.normal(0, 0.4), z + rng.normal(0, 0.4)
        if all(not _footprint_hit(o, x, z) for o in scene.objects):
            break
    yaw = heading + rng.uniform(-1.2, 1.2)
    pitch = np.radians(rng.uniform(22, 34))
    roll = np.radians(rng.normal(0, 1.5))
    pos = (x, rng.normal(1.8, 0.03), z)
    return look(pos, yaw, pitch, roll, kinect2_matrix(height, width), height, width)


def _footprint_hit(obj: SceneObject, x: float, z: float, margin: float = 0.5) -> bool:
    c = np.vstack([p.corners() for p in obj.parts])
    return (
        c[:, 0].min() - margin < x < c[:, 0].max() + margin
        and c[:, 2].min() - margin < z < c[:, 2].max() + margin
    )
