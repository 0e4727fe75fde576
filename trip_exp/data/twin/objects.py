"""Builders of the site's objects (pallets, planks, pipes, rolls, buckets, cables, ladders,
trestles, pillars), each resting on the floor or on another object."""

from __future__ import annotations

import numpy as np

from .scene import Part, SceneObject, box, cylinder, rot_x, rot_y, rot_z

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
