"""The synthetic twin of the Trip data set: ray-cast construction-site floors, seen by a Kinect 2.

The real frames cannot be downloaded here, so the default data set is rendered. Each of the four
floors is a room with pillars and clutter laid out once; frames are views of it from a tripod at
about 1.8 m. Colour comes from textured, lit surfaces; depth from a simulated Kinect 2 (range
0.5-4.5 m, noise growing with distance, holes on dark or shiny surfaces and at depth edges, and a
coarser sensor grid, so thin cables vanish from depth). Labels follow the labellers' rule: an
object lower than 0.5 m above the ground is a trip hazard, and only its visible pixels count.
The same object kinds, in the same colours, appear as hazards and as non-hazards (a ladder lying
or standing, a pipe on the floor or on a trestle). Files are written in the real layout.
"""

from __future__ import annotations

import io
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import scipy.io

from ..progress import bar as progress_bar
from .hha import hha_file, hha_folders, kinect2_matrix, prepare_folders, write_images
from .layout import depth_from_units

SYNTH_VERSION = 2  # 2: HHA/ and HHA_2/ written with the frames
HAZARD_HEIGHT_M = 0.5
SEQUENCES = (
    "2016-08-12-10-09-26_groundfloorCarPark",
    "2016-08-12-10-24-02_2ndFloorCarPark",
    "2016-08-12-10-36-59_4thFloorApartments",
    "2016-08-12-10-49-13_7thFloorApartments",
)
DEFAULT_FRAMES = (30, 32, 40, 16)
DEPTH_UNIT_M = 0.001  # depth PNGs hold millimetres
KINECT_RANGE_M = (0.5, 4.5)
DEPTH_SENSOR_SCALE = 0.4  # the depth grid is this fraction of the colour grid per axis
NEAR_M = 0.05
PAPER_FLOOR_LIMIT_M = 1.9  # HHA_2: the paper's floor limit below the camera
_MAT_HEADER = b"MATLAB 5.0 MAT-file, written by trip_exp.data.synthetic".ljust(116)

# Texture kinds; index into the texture functions in _texture().
CONCRETE, WOOD, METAL, PLASTIC, PLASTER, RUBBER = range(6)


# --- scene description -------------------------------------------------------------------------


@dataclass(frozen=True)
class Material:
    albedo: tuple[float, float, float]  # linear RGB in [0, 1]
    texture: int = PLASTIC
    reflectivity: float = 1.0  # fraction of depth returns the sensor gets from it
    specular: float = 0.0


@dataclass
class Part:
    """A box (``size`` = half extents) or a cylinder along local y (``size`` = radius, half
    length, unused) placed by ``centre`` and the local-to-world ``rotation``."""

    shape: str
    centre: np.ndarray
    rotation: np.ndarray
    size: np.ndarray

    def corners(self) -> np.ndarray:
        """World coordinates of the corners of the part's local bounding box (8 x 3)."""
        if self.shape == "box":
            half = self.size
        else:
            half = np.array([self.size[0], self.size[1], self.size[0]])
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return self.centre + (signs * half) @ self.rotation.T


@dataclass
class SceneObject:
    kind: str
    material: int
    parts: list[Part]

    @property
    def top(self) -> float:
        return float(max(p.corners()[:, 1].max() for p in self.parts))

    @property
    def hazard(self) -> bool:
        """The labellers' rule: the whole object lies below 0.5 m above the ground."""
        return self.top < HAZARD_HEIGHT_M


@dataclass
class Light:
    position: np.ndarray
    colour: np.ndarray
    power: float


@dataclass
class Scene:
    room: tuple[float, float, float, float, float]  # x0, x1, z0, z1, ceiling height
    materials: list[Material]  # 0 floor, 1 ceiling, 2 walls, then objects'
    objects: list[SceneObject]
    lights: list[Light]
    ambient: float
    floor_lines: tuple[float, tuple[float, float, float]] | None = None  # spacing, paint
    noise_tiles: np.ndarray = field(default=None, repr=False)

    def add_material(self, material: Material) -> int:
        self.materials.append(material)
        return len(self.materials) - 1


@dataclass
class Camera:
    position: np.ndarray
    rotation: np.ndarray  # camera-to-world; columns are right, down, forward
    K: np.ndarray
    height: int
    width: int


def look(position, yaw: float, pitch: float, roll: float, K, height: int, width: int) -> Camera:
    """A camera at ``position`` turned by ``yaw`` about the vertical, tilted down by ``pitch``
    and rolled by ``roll`` (radians)."""
    forward = np.array([np.sin(yaw) * np.cos(pitch), -np.sin(pitch), np.cos(yaw) * np.cos(pitch)])
    right = np.array([np.cos(yaw), 0.0, -np.sin(yaw)])
    down = np.cross(right, forward)
    c, s = np.cos(roll), np.sin(roll)
    right, down = c * right + s * down, -s * right + c * down
    return Camera(
        np.asarray(position, float), np.stack([right, down, forward], 1), K, height, width
    )


def rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def box(centre, half, rotation=None) -> Part:
    return Part("box", np.asarray(centre, float), _rot(rotation), np.asarray(half, float))


def cylinder(centre, radius: float, half_length: float, rotation=None) -> Part:
    size = np.array([radius, half_length, 0.0])
    return Part("cylinder", np.asarray(centre, float), _rot(rotation), size)


def _rot(rotation) -> np.ndarray:
    return np.eye(3) if rotation is None else np.asarray(rotation, float)


# --- object builders (metres; y is height above the floor) ---------------------------------------
# Each takes a floor position, a heading, the height it stands on (0 = floor) and a material.


def pallets(x, z, yaw, base, mat, count=1) -> SceneObject:
    """A stack of ``count`` EUR pallets (1.2 x 0.8 x 0.144 m): slats, blocks and runners."""
    R = rot_y(yaw)
    parts = []
    for k in range(count):
        y0 = base + k * 0.144
        for sx in (-0.5, -0.25, 0.0, 0.25, 0.5):  # top deck slats
            parts.append(box(_at(x, z, R, sx, y0 + 0.133, 0), (0.05, 0.011, 0.6), R))
        for sx in (-0.5, 0.0, 0.5):  # blocks and bottom boards
            parts.append(box(_at(x, z, R, sx, y0 + 0.061, 0), (0.05, 0.05, 0.6), R))
            parts.append(box(_at(x, z, R, sx, y0 + 0.011, 0), (0.07, 0.011, 0.6), R))
    return SceneObject("pallet", mat, parts)


def plank(x, z, yaw, base, mat, length=2.4, width=0.2, thick=0.04) -> SceneObject:
    R = rot_y(yaw)
    return SceneObject(
        "plank", mat, [box((x, base + thick / 2, z), (width / 2, thick / 2, length / 2), R)]
    )


def pipe(x, z, yaw, base, mat, length=2.0, radius=0.05) -> SceneObject:
    R = rot_y(yaw) @ rot_x(np.pi / 2)  # local y (the axis) lies horizontal
    return SceneObject("pipe", mat, [cylinder((x, base + radius, z), radius, length / 2, R)])


def paper_roll(x, z, yaw, base, mat, standing=False, radius=0.2, length=1.2) -> SceneObject:
    if standing:
        return SceneObject(
            "paper_roll", mat, [cylinder((x, base + length / 2, z), radius, length / 2)]
        )
    R = rot_y(yaw) @ rot_x(np.pi / 2)
    return SceneObject("paper_roll", mat, [cylinder((x, base + radius, z), radius, length / 2, R)])


def bucket(x, z, yaw, base, mat, radius=0.15, height=0.36) -> SceneObject:
    return SceneObject("bucket", mat, [cylinder((x, base + height / 2, z), radius, height / 2)])


def cable(x, z, yaw, base, mat, rng, length=3.0, radius=0.008, kind="cable") -> SceneObject:
    """A cable or hose lying in a smooth random curve, built from short cylinders."""
    seg = max(0.12, 10 * radius)
    n = max(2, int(length / seg))
    heading = yaw + np.cumsum(rng.normal(0, 0.35, n))
    steps = seg * np.stack([np.sin(heading), np.cos(heading)], 1)
    pts = np.vstack([[x, z], [x, z] + np.cumsum(steps, 0)])
    parts = []
    for (ax, az), (bx, bz), h in zip(pts[:-1], pts[1:], heading, strict=True):
        mid = ((ax + bx) / 2, base + radius, (az + bz) / 2)
        parts.append(cylinder(mid, radius, seg / 2 + radius, rot_y(h) @ rot_x(np.pi / 2)))
    return SceneObject(kind, mat, parts)


def ladder(x, z, yaw, base, mat, pose="lying", length=2.4, width=0.42) -> SceneObject:
    """An aluminium-style ladder ``lying`` flat, ``leaning`` at 75 degrees, or an A-frame
    stepladder (``standing``) whose two flights are ``length`` long."""
    if pose == "standing":
        spread = 0.3  # each flight's tilt from the vertical, radians
        parts = []
        for sign in (1, -1):
            R = rot_y(yaw) @ rot_x(-sign * spread)
            foot = np.array([x, base, z]) + rot_y(yaw) @ np.array(
                [0, 0, sign * np.sin(spread) * length]
            )
            parts += _ladder_parts(foot, R, length, width)
    else:
        tilt = {"lying": np.pi / 2, "leaning": np.radians(15)}[pose]
        R = rot_y(yaw) @ rot_x(tilt)
        parts = _ladder_parts(np.array([x, base, z]), R, length, width)
    return SceneObject("ladder", mat, _rest_on(parts, base))


def _rest_on(parts: list[Part], base: float) -> list[Part]:
    """Shift the parts up or down so the lowest of them touches the height ``base``."""
    lift = base - min(p.corners()[:, 1].min() for p in parts)
    for p in parts:
        p.centre = p.centre + np.array([0.0, lift, 0.0])
    return parts


def _ladder_parts(foot, R, length, width) -> list[Part]:
    """Rails along local y from ``foot``, rungs every 0.28 m; local x spans the width."""
    parts = []
    for sx in (-width / 2, width / 2):
        parts.append(
            box(foot + R @ np.array([sx, length / 2, 0.035]), (0.025, length / 2, 0.035), R)
        )
    for ry in np.arange(0.2, length - 0.1, 0.28):
        axis_x = R @ rot_z(np.pi / 2)  # rung axis along the width
        parts.append(cylinder(foot + R @ np.array([0, ry, 0.035]), 0.016, width / 2, axis_x))
    return parts


def trestle(x, z, yaw, base, mat, height=0.85, length=1.8, depth=0.6) -> SceneObject:
    R = rot_y(yaw)
    parts = [box(_at(x, z, R, 0, base + height - 0.02, 0), (depth / 2, 0.02, length / 2), R)]
    for sx in (-depth / 2 + 0.05, depth / 2 - 0.05):
        for sz in (-length / 2 + 0.1, length / 2 - 0.1):
            parts.append(
                box(
                    _at(x, z, R, sx, base + (height - 0.04) / 2, sz),
                    (0.03, (height - 0.04) / 2, 0.03),
                    R,
                )
            )
    return SceneObject("trestle", mat, parts)


def pillar(x, z, ceiling, mat, side=0.45) -> SceneObject:
    return SceneObject("pillar", mat, [box((x, ceiling / 2, z), (side / 2, ceiling / 2, side / 2))])


def _at(x, z, R, lx, y, lz) -> np.ndarray:
    return np.array([x, 0.0, z]) + R @ np.array([lx, 0.0, lz]) + np.array([0.0, y, 0.0])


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
    # a trestle with things on its top: the same kinds, but not hazards up there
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


# --- ray casting --------------------------------------------------------------------------------


@dataclass
class Render:
    depth: np.ndarray  # camera z in metres (float32), inf where nothing was hit
    object_id: np.ndarray  # int32, -1 for room surfaces
    material: np.ndarray  # int16
    normal: np.ndarray  # H x W x 3, world
    point: np.ndarray  # H x W x 3, world
    uv: np.ndarray  # H x W x 2, surface coordinates in metres (for textures)


def render(scene: Scene, cam: Camera) -> Render:
    """Cast one ray per pixel centre; keep the nearest hit of the room and every object."""
    H, W = cam.height, cam.width
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    K = cam.K
    # Unnormalised directions with camera-z = 1, so the ray parameter t is the depth.
    dirs_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    dirs = (dirs_cam @ cam.rotation.T).astype(np.float32)
    o = cam.position.astype(np.float32)
    t, normal, mat, uv = _hit_room(scene, o, dirs)
    obj_id = np.full((H, W), -1, np.int32)
    for i, obj in enumerate(scene.objects):
        for part in obj.parts:
            rect = _screen_rect(part, cam)
            if rect is None:
                continue
            v0, v1, u0, u1 = rect
            d = dirs[v0:v1, u0:u1]
            pt, pn, puv = _hit_part(part, o, d)
            closer = pt < t[v0:v1, u0:u1]
            if not closer.any():
                continue
            t[v0:v1, u0:u1][closer] = pt[closer]
            normal[v0:v1, u0:u1][closer] = pn[closer]
            uv[v0:v1, u0:u1][closer] = puv[closer]
            mat[v0:v1, u0:u1][closer] = obj.material
            obj_id[v0:v1, u0:u1][closer] = i
    point = o + dirs * t[..., None]
    return Render(t.astype(np.float32), obj_id, mat, normal, point, uv)


def _screen_rect(part: Part, cam: Camera):
    """Pixel rows/columns the part can cover, or None when it is behind or off screen.

    The part's bounding box is clipped at the near plane (its edges that cross it add their
    crossing points), so a pillar beside the camera does not cost a full-image test."""
    corners = (part.corners() - cam.position) @ cam.rotation  # camera coordinates
    z = corners[:, 2]
    front = z >= NEAR_M
    if not front.any():
        return None
    points = [corners[front]]
    if not front.all():
        a, b = _BOX_EDGES.T
        cross = front[a] != front[b]
        za, zb = z[a[cross]], z[b[cross]]
        w = ((NEAR_M - za) / (zb - za))[:, None]
        points.append(corners[a[cross]] + w * (corners[b[cross]] - corners[a[cross]]))
    pts = np.vstack(points)
    uvs = pts[:, :2] / pts[:, 2:3] * np.diag(cam.K)[:2] + cam.K[:2, 2]
    u0, v0 = np.floor(uvs.min(0)).astype(int)
    u1, v1 = np.ceil(uvs.max(0)).astype(int) + 1
    u0, u1 = max(u0, 0), min(u1, cam.width)
    v0, v1 = max(v0, 0), min(v1, cam.height)
    if u0 >= u1 or v0 >= v1:
        return None
    return v0, v1, u0, u1


# The 12 edges of a box whose corners are numbered as in Part.corners (bit 2: x, 1: y, 0: z).
_BOX_EDGES = np.array([(i, i | bit) for i in range(8) for bit in (1, 2, 4) if not i & bit])


def _hit_room(scene: Scene, o, dirs):
    """Exit point of the rays from the room's box: floor, ceiling or a wall."""
    x0, x1, z0, z1, ceil_h = scene.room
    lo, hi = np.array([x0, 0.0, z0]), np.array([x1, ceil_h, z1])
    with np.errstate(divide="ignore", invalid="ignore"):
        t_axes = np.where(dirs > 0, (hi - o) / dirs, (lo - o) / dirs)
    t_axes = np.where(np.isfinite(t_axes) & (t_axes > 0), t_axes, np.inf)
    axis = t_axes.argmin(-1)
    t = np.take_along_axis(t_axes, axis[..., None], -1)[..., 0]
    sign = np.sign(np.take_along_axis(dirs, axis[..., None], -1)[..., 0])
    normal = np.zeros(dirs.shape, np.float32)
    np.put_along_axis(normal, axis[..., None], -sign[..., None], -1)
    p = o + dirs * t[..., None]
    mat = np.where(axis == 1, np.where(sign < 0, 0, 1), 2).astype(np.int16)
    uv = np.where(
        (axis == 1)[..., None],
        p[..., [0, 2]],
        np.where((axis == 0)[..., None], p[..., [2, 1]], p[..., [0, 1]]),
    )
    return t, normal, mat, uv


def _hit_part(part: Part, o, dirs):
    R = part.rotation.astype(np.float32)
    p = ((o - part.centre) @ part.rotation).astype(np.float32)  # local origin, same for all rays
    d = dirs @ R
    if part.shape == "box":
        t, n_local, uv = _hit_box(p, d, part.size)
    else:
        t, n_local, uv = _hit_cylinder(p, d, part.size[0], part.size[1])
    return t, n_local @ R.T, uv


def _hit_box(p, d, half):
    half = half.astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        ta, tb = (-half - p) * inv, (half - p) * inv
    tmin, tmax = np.minimum(ta, tb), np.maximum(ta, tb)
    tmin = np.where(np.isnan(tmin), -np.inf, tmin)
    tmax = np.where(np.isnan(tmax), np.inf, tmax)
    axis = tmin.argmax(-1)
    t_near = np.take_along_axis(tmin, axis[..., None], -1)[..., 0]
    t_far = tmax.min(-1)
    hit = (t_near <= t_far) & (t_near > NEAR_M)
    t = np.where(hit, t_near, np.inf)
    sign = -np.sign(np.take_along_axis(d, axis[..., None], -1)[..., 0])
    n = np.zeros(d.shape, np.float32)
    np.put_along_axis(n, axis[..., None], sign[..., None], -1)
    q = p + d * np.where(hit, t, 0)[..., None]
    uv = np.where(
        (axis == 0)[..., None],
        q[..., [2, 1]],
        np.where((axis == 1)[..., None], q[..., [0, 2]], q[..., [0, 1]]),
    )
    return t, n, uv


def _hit_cylinder(p, d, r, half_len):
    a = d[..., 0] ** 2 + d[..., 2] ** 2
    b = 2 * (p[0] * d[..., 0] + p[2] * d[..., 2])
    c = p[0] ** 2 + p[2] ** 2 - r * r
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t_side = (-b - np.sqrt(disc)) / (2 * a)
    y_side = p[1] + t_side * d[..., 1]
    side_ok = (disc >= 0) & (t_side > NEAR_M) & (np.abs(y_side) <= half_len)
    t_side = np.where(side_ok, t_side, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        cap_y = np.where(d[..., 1] < 0, half_len, -half_len)  # the cap facing the ray
        t_cap = (cap_y - p[1]) / d[..., 1]
    qx, qz = p[0] + t_cap * d[..., 0], p[2] + t_cap * d[..., 2]
    cap_ok = np.isfinite(t_cap) & (t_cap > NEAR_M) & (qx * qx + qz * qz <= r * r)
    t_cap = np.where(cap_ok, t_cap, np.inf)
    on_side = t_side <= t_cap
    t = np.minimum(t_side, t_cap)
    q = p + d * np.where(np.isfinite(t), t, 0)[..., None]
    n = np.where(
        on_side[..., None],
        np.stack([q[..., 0] / r, np.zeros_like(t), q[..., 2] / r], -1),
        np.stack([np.zeros_like(t), np.sign(cap_y), np.zeros_like(t)], -1),
    )
    uv = np.where(
        on_side[..., None],
        np.stack([np.arctan2(q[..., 2], q[..., 0]) * r, q[..., 1]], -1),
        q[..., [0, 2]],
    )
    return t, n, uv


# --- appearance ----------------------------------------------------------------------------------


def _noise_tiles(rng, size: int = 256) -> np.ndarray:
    """Smooth tileable value noise at four scales, each roughly zero-mean, unit-ish range."""
    tiles = []
    for cells in (4, 16, 64, 256):
        grid = rng.standard_normal((cells, cells)).astype(np.float32)
        reps = np.tile(grid, (2, 2))
        big = cv2.resize(reps, (2 * size, 2 * size), interpolation=cv2.INTER_CUBIC)
        tiles.append(big[size // 2 : size // 2 + size, size // 2 : size // 2 + size])
    t = np.stack(tiles)
    return t / np.abs(t).max(axis=(1, 2), keepdims=True)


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
        grain = np.sin(2 * np.pi * (v * 25 + 1.5 * _sample(tiles, 2, u, v, 20)))
        return 1 + 0.10 * grain + 0.06 * _sample(tiles, 3, u, v, 90)
    if kind == METAL:
        return 1 + 0.05 * _sample(tiles, 3, u * 0.05, v, 300)
    if kind == PLASTER:
        return 1 + 0.05 * _sample(tiles, 2, u, v, 30)
    if kind == RUBBER:
        return 1 + 0.06 * _sample(tiles, 3, u, v, 120)
    return 1 + 0.03 * _sample(tiles, 2, u, v, 40)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / (np.sqrt(np.einsum("...i,...i->...", v, v))[..., None] + 1e-9)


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
        dist2 = np.einsum("...i,...i->...", to_l, to_l)
        to_l /= np.sqrt(dist2)[..., None]
        gain = np.clip(np.einsum("...i,...i->...", n, to_l), 0, None)
        if k == 0 and specular.any():
            halfway = _unit(to_l + view)
            gain += specular * np.clip(np.einsum("...i,...i->...", n, halfway), 0, None) ** 40
        gain *= np.float32(lamp.power) / (1.0 + dist2)
        light += gain[..., None] * lamp.colour.astype(np.float32)
    img = albedo * light
    H, W = r.material.shape
    yy, xx = np.mgrid[0:H, 0:W]
    vignette = 1 - 0.35 * (((xx - W / 2) / W) ** 2 + ((yy - H / 2) / H) ** 2) * 2
    noise = rng.standard_normal(img.shape, dtype=np.float32) * np.float32(0.012)
    img = img * vignette[..., None].astype(np.float32) + noise
    img = np.clip(img, 0, 1) ** (1 / 2.2)
    img = cv2.GaussianBlur(img.astype(np.float32), (3, 3), 0.6)
    return np.round(np.clip(img, 0, 1) * 255).astype(np.uint8)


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
    blobs = cv2.GaussianBlur(
        rng.standard_normal((h, w)).astype(np.float32), (0, 0), max(0.6, 2.5 * w / 384)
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


# --- writing the data set -----------------------------------------------------------------------


@dataclass(frozen=True)
class TwinSpec:
    seed: int = 0
    height: int = 540
    width: int = 960
    frames: tuple[int, ...] = DEFAULT_FRAMES

    def __post_init__(self):
        if len(self.frames) != len(SEQUENCES) or min(self.frames) < 1:
            raise ValueError(f"frames must be {len(SEQUENCES)} positive counts, got {self.frames}")
        if self.height < 16 or self.width < 16:
            raise ValueError(
                f"height and width must be at least 16, got {self.height} x {self.width}"
            )


def render_frame(spec: TwinSpec, floor: int, index: int, scene: Scene | None = None):
    """Colour, depth (m), labels, masks, kinds and the camera of one frame of the twin."""
    scene = scene if scene is not None else floor_scene(spec, floor)
    rng = np.random.default_rng([spec.seed, floor, 1, index])
    cam = camera_for_frame(scene, rng, spec.height, spec.width)
    r = render(scene, cam)
    colour = shade(scene, cam, r, rng)
    depth = sense_depth(scene, r, rng)
    labels, masks, kinds = label(scene, r)
    return colour, depth, labels, masks, kinds, cam


def floor_scene(spec: TwinSpec, floor: int) -> Scene:
    style = floor_style(SEQUENCES[floor])
    return build_floor(style, np.random.default_rng([spec.seed, floor, 0]))


def frame_names(floor: int, index: int) -> tuple[str, str]:
    """(<idx>, <stamp>) like the real files': frames every 0.5 s of a 30 fps video."""
    frame_no = 15 * index + 7 * floor + 3
    stamp = 1470960566_000000 + floor * 900_000000 + index * 500_000
    return f"{frame_no:04d}-{index % 9 + 1}", f"{stamp}"


def write_frame(seq_dir: Path, idx: str, stamp: str, colour, depth, labels, masks, kinds):
    cv2.imwrite(
        str(seq_dir / "colour" / f"colourimg_{idx}_{stamp}.png"),
        cv2.cvtColor(colour, cv2.COLOR_RGB2BGR),
    )
    depth_units = np.round(depth / DEPTH_UNIT_M).astype(np.uint16)
    cv2.imwrite(str(seq_dir / "depth" / f"depthimg_{idx}_{stamp}.png"), depth_units)
    write_label_mat(
        seq_dir / "labels" / f"colourimg_{idx}_{stamp}_objects.mat", labels, masks, kinds
    )
    return depth_units


def write_label_mat(path: Path, labels, masks, kinds) -> None:
    """A label file like the Object Labelling Tool's: ``binary_labels`` and an ``objects``
    struct array whose third field is each object's mask. The header carries no date, so the
    same labels give the same bytes."""
    objects = np.zeros((1, len(masks)), dtype=[("name", "O"), ("bbox", "O"), ("mask", "O")])
    for i, (mask, kind) in enumerate(zip(masks, kinds, strict=True)):
        ys, xs = np.nonzero(mask)
        objects[0, i] = (
            kind,
            np.array([xs.min(), ys.min(), xs.max(), ys.max()], float) + 1,
            mask.astype(np.uint8),
        )
    buf = io.BytesIO()
    scipy.io.savemat(
        buf, {"binary_labels": labels.astype(np.uint8), "objects": objects}, do_compression=True
    )
    data = bytearray(buf.getvalue())
    data[:116] = _MAT_HEADER
    path.write_bytes(bytes(data))


def generate(
    spec: TwinSpec,
    out: Path,
    preview: bool = False,
    jobs: int = 1,
    force: bool = False,
    progress: bool = True,
    hha: bool = True,
) -> Path:
    """Write the twin under ``out`` in the real layout, with ``HHA/`` and ``HHA_2/`` unless
    ``hha`` is False. It is written to a temporary folder beside ``out`` and moved into place
    at the end, so a crash leaves no half data set."""
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not force:
        raise FileExistsError(f"{out} exists and is not empty; pass --force to replace it")
    remove_dead_partials(out)
    tmp = out.with_name(f"{out.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        _render(spec, tmp, jobs, preview, progress, hha)
    except BaseException:  # Ctrl-C, SIGTERM, a full disk: no half twin is left behind
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return out


def remove_dead_partials(out: Path) -> None:
    """Half-rendered twins of processes that are gone (SIGKILL): never reused, so removed."""
    for old in out.parent.glob(f"{out.name}.partial-*"):
        pid = old.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            shutil.rmtree(old, ignore_errors=True)


def _render(spec: TwinSpec, tmp: Path, jobs: int, preview: bool, progress: bool, hha: bool):
    for name in SEQUENCES:
        for sub in ("colour", "depth", "labels"):
            (tmp / name / sub).mkdir(parents=True)
        if hha:
            prepare_folders(tmp / name, PAPER_FLOOR_LIMIT_M, DEPTH_UNIT_M, twin_camera(spec))
    tasks = [(spec, f, i, str(tmp), hha) for f, n in enumerate(spec.frames) for i in range(n)]
    if jobs > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(jobs) as pool:
            for _ in _bar(pool.imap(_frame_task, tasks, chunksize=2), len(tasks), progress):
                pass
    else:
        for task in _bar(tasks, len(tasks), progress):
            _frame_task(task)
    meta = {
        "generator": "trip_exp.data.synthetic",
        "version": SYNTH_VERSION,
        "seed": spec.seed,
        "height": spec.height,
        "width": spec.width,
        "frames": list(spec.frames),
        "depth_unit_m": DEPTH_UNIT_M,
        "K": twin_camera(spec).tolist(),
    }
    (tmp / "twin.json").write_text(json.dumps(meta, indent=2) + "\n")
    if preview:
        write_previews(tmp)


def _bar(it, total: int, show: bool):
    return progress_bar(it, total=total, desc="rendering the twin", unit="frame", show=show)


def twin_folder(spec: TwinSpec, cache_dir: Path) -> Path:
    frames = "-".join(map(str, spec.frames))
    return (
        Path(cache_dir)
        / f"twin-v{SYNTH_VERSION}-seed{spec.seed}-{spec.height}x{spec.width}-{frames}"
    )


def cached_twin(spec: TwinSpec, cache_dir: Path, progress: bool = True) -> Path:
    """The twin for ``spec`` under ``cache_dir``, generated on first use. Its folder name holds
    every parameter, so a changed parameter gives a new data set, never a stale one."""
    from ..locking import file_lock

    out = twin_folder(spec, cache_dir)
    if (out / "twin.json").is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    # Jobs started at once need the same twin: one makes it, the others wait and read it (a
    # second maker would replace the folder under the first one's readers).
    with file_lock(out.with_name(f".{out.name}.lock")):
        if (out / "twin.json").is_file():
            return out
        return generate(spec, out, progress=progress, force=True)


_SCENE_CACHE: dict = {}


def _frame_task(task) -> None:
    spec, floor, index, tmp, with_hha = task
    key = (spec, floor)  # tasks come floor by floor: build each floor's scene once per process
    if key not in _SCENE_CACHE:
        _SCENE_CACHE.clear()
        _SCENE_CACHE[key] = floor_scene(spec, floor)
    scene = _SCENE_CACHE[key]
    colour, depth, labels, masks, kinds, _ = render_frame(spec, floor, index, scene)
    idx, stamp = frame_names(floor, index)
    seq_dir = Path(tmp) / SEQUENCES[floor]
    units = write_frame(seq_dir, idx, stamp, colour, depth, labels, masks, kinds)
    if not with_hha:
        return
    # HHA from the depth as it was written, so it equals the HHA of the depth PNG read back.
    outs = [
        (str(hha_file(seq_dir, name, idx, stamp)), limit)
        for name, limit in hha_folders(PAPER_FLOOR_LIMIT_M)
    ]
    write_images(depth_from_units(units, DEPTH_UNIT_M), twin_camera(spec), outs)


def twin_camera(spec: TwinSpec) -> np.ndarray:
    return kinect2_matrix(spec.height, spec.width)


def write_previews(root: Path, rows: int = 6) -> list[Path]:
    """One contact sheet per floor: colour, depth (metres, a colour bar; black where the
    sensor had no reading) and the labels over colour, each column titled, with a legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from .layout import discover, read_frame

    out_dir = Path(root) / "preview"
    out_dir.mkdir(exist_ok=True)
    written = []
    for seq in discover(root):
        picks = np.linspace(0, len(seq.frames) - 1, min(rows, len(seq.frames))).round().astype(int)
        h, w = read_frame(seq.frames[0], DEPTH_UNIT_M).shape
        height = 13 * len(picks) * h / (3 * w) + 1.0
        fig, axes = plt.subplots(
            len(picks), 3, figsize=(13, height), squeeze=False, layout="constrained"
        )
        cmap = plt.get_cmap("turbo").with_extremes(bad="black")
        for row, k in zip(axes, picks, strict=True):
            f = read_frame(seq.frames[k], DEPTH_UNIT_M)
            row[0].imshow(f.colour)
            row[0].set_ylabel(f"frame {f.files.index}", fontsize=8)
            lo, hi = KINECT_RANGE_M
            shown = row[1].imshow(np.ma.masked_equal(f.depth, 0), cmap=cmap, vmin=lo, vmax=hi)
            row[2].imshow(_label_picture(f))
            for ax in row:
                ax.set_xticks([])
                ax.set_yticks([])
        titles = ("colour", "depth (black: no reading)", "trip labels over colour")
        for ax, title in zip(axes[0], titles, strict=True):
            ax.set_title(title, fontsize=10)
        fig.colorbar(shown, ax=axes[:, 1].tolist(), shrink=0.6, label="depth (metres)")
        legend = [
            Patch(color=(1.0, 0.16, 0.16), label="trip hazard (binary_labels)"),
            Patch(facecolor="none", edgecolor=(1.0, 1.0, 0.0), label="one object (objects)"),
        ]
        fig.legend(handles=legend, loc="outside lower center", ncol=2, fontsize=9, frameon=False)
        fig.suptitle(f"{seq.name}: {len(seq.frames)} frames, {len(picks)} shown")
        path = out_dir / f"{seq.name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written


def _label_picture(frame) -> np.ndarray:
    """Colour dimmed, trip pixels red, each object outlined in yellow and, when it is thin
    (a cable), boxed as well so that it does not vanish at preview size."""
    pic = (frame.colour * 0.5).astype(np.uint8)
    pic[frame.labels > 0] = (255, 40, 40)
    thickness = max(1, round(frame.shape[1] / 400))
    for mask in frame.objects:
        m = mask.astype(np.uint8)
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(pic, contours, -1, (255, 255, 0), thickness)
        x, y, bw, bh = cv2.boundingRect(m)
        if min(bw, bh) <= 3 * thickness:
            corner, end = (x - 4, y - 4), (x + bw + 4, y + bh + 4)
            cv2.rectangle(pic, corner, end, (255, 255, 0), thickness)
    return pic
