"""The scene description: materials, box and cylinder parts, objects, lights, the room and
the camera (metres; y is height above the floor), and the data set's constants."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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
# The module's old name: the twin's label files stay byte-identical.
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
