"""Ray casting: each pixel's nearest surface (room or object part) and what it hit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import exact
from .scene import NEAR_M, Camera, Part, Scene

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
    dirs = exact.rotate(dirs_cam, cam.rotation.T).astype(np.float32)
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
    d = exact.rotate(dirs, R)
    if part.shape == "box":
        t, n_local, uv = _hit_box(p, d, part.size)
    else:
        t, n_local, uv = _hit_cylinder(p, d, part.size[0], part.size[1])
    return t, exact.rotate(n_local, R.T), uv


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
        np.stack([exact.atan2(q[..., 2], q[..., 0]).astype(np.float32) * r, q[..., 1]], -1),
        q[..., [0, 2]],
    )
    return t, n, uv
