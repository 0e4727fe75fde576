"""HHA: the golden NYU frame from Gupta's MATLAB toolbox, the missing mask, the floor limit,
bad input, and the command that writes HHA folders."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from helpers import make_dataset

from trip_exp.data import discover, hha, read_frame
from trip_exp.data import twin as s
from trip_exp.data.hha import kinect2_matrix

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "nyu_hha"
# NYU's colour camera as the toolbox uses it (1-based pixels), shifted to 0-based centres.
NYU_K = np.array(
    [
        [518.85790117450188, 0, 325.58244941119034 - 1],
        [0, 519.46961112127485, 253.73616633400465 - 1],
        [0, 0, 1],
    ]
)


def golden():
    depth = cv2.imread(str(FIXTURES / "depth_filled.png"), cv2.IMREAD_UNCHANGED) / 10000.0
    raw = cv2.imread(str(FIXTURES / "depth_raw.png"), cv2.IMREAD_UNCHANGED) / 10000.0
    matlab = cv2.imread(str(FIXTURES / "hha_matlab_bgr.png"), cv2.IMREAD_UNCHANGED)[..., ::-1]
    return depth, raw, matlab


def test_matches_the_matlab_toolbox_on_the_golden_nyu_frame():
    depth, _, matlab = golden()
    ours = hha.encode(depth, NYU_K)
    diff = np.abs(ours.astype(int) - matlab)
    assert (diff == 0).mean() >= 0.999
    assert (diff <= 1).mean() >= 0.9999
    for channel in range(3):  # no channel may hide behind the others
        assert (diff[..., channel] == 0).mean() >= 0.999


def test_missing_mask_only_changes_the_angle():
    depth, raw, _ = golden()
    plain = hha.encode(depth, NYU_K)
    masked = hha.encode(depth, NYU_K, raw_depth_m=raw)
    assert (masked[..., 0] == plain[..., 0]).all()  # disparity uses the filled depth
    changed = masked[..., 2] != plain[..., 2]
    assert 0.01 < changed.mean() < 0.5
    # a window with no reading at all has no normal: the toolbox's 180 degrees
    no_reading = (
        cv2.boxFilter(
            (raw > 0).astype(np.float64),
            -1,
            (7, 7),
            normalize=False,
            borderType=cv2.BORDER_CONSTANT,
        )
        == 0
    )
    assert no_reading.any()
    assert (masked[..., 2][no_reading] == 180 + 38).all()
    assert (masked[..., 2][~no_reading] < 180 + 38).mean() > 0.99
    # an all-valid raw depth is the same as no mask
    assert (hha.encode(depth, NYU_K, raw_depth_m=depth) == plain).all()


def plane_scene(pitch_deg=30, h=120, w=160, wall=True):
    """Filled depth of a floor 1.8 m below a pitched camera, with a wall ahead: ray-cast."""
    scene = s.Scene(
        room=(-8, 8, -1, 4.0 if wall else 60, 3.0),
        materials=[s.Material((0.5,) * 3)] * 3,
        objects=[],
        lights=[],
        ambient=1,
    )
    K = kinect2_matrix(h, w)
    cam = s.look((0, 1.8, 0), 0.0, np.radians(pitch_deg), 0.0, K, h, w)
    r = s.render(scene, cam)
    return r.depth.astype(np.float64), K, r


def test_floor_and_wall_of_a_ray_cast_room():
    depth, K, r = plane_scene()
    out = hha.encode(depth, K)
    floor = (r.material == 0) & (r.depth < 3.5)
    wall = r.material == 2
    assert floor.sum() > 1000 and wall.sum() > 1000
    interior = cv2.erode(floor.astype(np.uint8), np.ones((23, 23))) > 0
    assert np.abs(out[..., 1][interior].astype(int) - 0).max() <= 1  # height above floor
    assert np.abs(out[..., 2][interior].astype(int) - 38).max() <= 1  # normal along gravity
    wall_in = cv2.erode(wall.astype(np.uint8), np.ones((23, 23))) > 0
    assert np.abs(out[..., 2][wall_in].astype(int) - 128).max() <= 1  # 90 degrees + 38
    z = depth[interior] * 100
    assert (out[..., 0][interior] == np.round(31000 / np.maximum(z, 100))).all()


def test_floor_limit_caps_a_floor_found_too_low():
    depth, K, r = plane_scene(wall=False)
    depth[60, 80] *= 1.5  # one noisy point far below the floor, as Kinect 2 noise makes
    plain = hha.encode(depth, K)
    limited = hha.encode(depth, K, floor_limit_m=1.9)
    floor = (r.material == 0) & (r.depth < 3.5)
    floor[55:66, 75:86] = False
    assert np.median(plain[..., 1][floor]) > 40  # floor placed far too low: heights inflated
    assert np.median(limited[..., 1][floor]) == pytest.approx(10, abs=1)  # 1.9 m - 1.8 m
    assert (plain[..., [0, 2]] == limited[..., [0, 2]]).all()
    assert (limited == hha.encode_variants(depth, K, floor_limits=(None, 1.9))[1]).all()


def test_no_visible_floor_still_encodes_with_the_fallback():
    depth = np.full((60, 80), 1.5)  # a wall ahead: no floor, the lowest point 0.75 m down
    K = kinect2_matrix(60, 80)
    out = hha.encode(depth, K)
    assert out.shape == (60, 80, 3) and out.dtype == np.uint8
    height = hha.height_above_floor(hha.point_cloud(depth * 100, K), np.array([0, 1.0, 0]))
    lowest = 100 * 1.5 * (59 - K[1, 2]) / K[1, 1]
    assert lowest < 90
    assert height.min() == pytest.approx(130 - lowest, abs=1e-6)  # floor taken 130 cm down
    assert out[..., 1].min() == round(130 - lowest)


@pytest.mark.parametrize(
    ("depth", "K", "message"),
    [
        (np.zeros((8, 8)), np.eye(3), "all zero"),
        (np.full((8, 8), np.nan), np.eye(3), "NaN"),
        (-np.ones((8, 8)), np.eye(3), "negative"),
        (np.ones((8, 8, 1)), np.eye(3), "must be 2-D"),
        (np.ones((8, 8)), np.eye(4), "3 x 3 camera matrix"),
    ],
)
def test_bad_input_is_one_clear_error(depth, K, message):
    with pytest.raises(hha.HHAError, match=message):
        hha.encode(depth, K)


def test_fill_depth_takes_the_nearest_reading():
    raw = np.array([[1.0, 0, 0, 2.0]])
    assert hha.fill_depth(raw).tolist() == [[1.0, 1.0, 2.0, 2.0]]


def run_hha(root, *args):
    return subprocess.run(
        [sys.executable, "-m", "trip_exp.data", "hha", str(root), *args],
        capture_output=True,
        text=True,
    )


def test_hha_command_writes_both_folders_and_skips_up_to_date_frames(tmp_path):
    make_dataset(tmp_path, frames=(2, 1, 1))
    proc = run_hha(tmp_path, "--floor-limit", "1.9", "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    assert "encoded 4 frame(s)" in proc.stdout
    seqs = discover(tmp_path)
    frame = read_frame(seqs[0].frames[0], 0.001, hha_dirs=["HHA", "HHA_2"])
    assert frame.hha["HHA"].shape == frame.colour.shape
    assert "encoded 0 frame(s)" in run_hha(tmp_path, "--floor-limit", "1.9").stdout
    later = time.time() + 5
    os.utime(seqs[1].frames[0].depth, (later, later))
    assert "encoded 1 frame(s)" in run_hha(tmp_path, "--floor-limit", "1.9").stdout
    # a changed floor limit makes HHA_2 again, not a mix of old and new
    assert "encoded 4 frame(s)" in run_hha(tmp_path, "--floor-limit", "2.1").stdout
    # so does another camera matrix
    assert (
        "encoded 4 frame(s)"
        in run_hha(tmp_path, "--floor-limit", "2.1", "--camera", "20,20,7.5,5.5").stdout
    )


def test_hha_command_names_a_bad_depth_file(tmp_path):
    files = make_dataset(tmp_path, frames=(1, 1))
    bad = next(iter(files.values()))[0]["depth"]
    cv2.imwrite(str(bad), np.zeros((12, 16), np.uint16))
    proc = run_hha(tmp_path)
    assert proc.returncode != 0
    assert (
        proc.stderr.strip().splitlines()[-1]
        == f"error: {bad}: raw depth is all zero: no depth to encode"
    )


def test_twin_carries_hha_of_its_own_camera(tmp_path):
    s.generate(s.TwinSpec(2, 48, 80, (1, 1, 1, 1)), tmp_path / "t", progress=False)
    for seq in discover(tmp_path / "t"):
        f = read_frame(seq.frames[0], s.DEPTH_UNIT_M, hha_dirs=["HHA", "HHA_2"])
        raw = f.depth
        expected = hha.encode_variants(
            hha.fill_depth(raw), kinect2_matrix(48, 80), raw, (None, 1.9)
        )
        assert (f.hha["HHA"] == expected[0]).all() and (f.hha["HHA_2"] == expected[1]).all()


def test_hha_beside_a_read_only_set(tmp_path):
    """`hha --out` leaves the data set untouched; `discover(root, hha_root)` reads it back."""
    root, out = tmp_path / "K2", tmp_path / "K2-hha"
    make_dataset(root, frames=(1, 1))
    before = sorted(p.relative_to(root) for p in root.rglob("*"))
    proc = run_hha(root, "--floor-limit", "1.9", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.relative_to(root) for p in root.rglob("*")) == before
    seqs = discover(root, out)
    frame = read_frame(seqs[0].frames[0], 0.001, hha_dirs=["HHA_2"])
    assert frame.files.hha["HHA_2"].is_relative_to(out)
    with pytest.raises(ValueError, match="HHA root .* does not exist"):
        discover(root, tmp_path / "nowhere")


def test_twin_without_hha_then_hha_out_matches_the_twin_with_it(tmp_path):
    spec = s.TwinSpec(3, 48, 80, (1, 1, 1, 1))
    plain = s.generate(spec, tmp_path / "plain", progress=False, hha=False)
    assert not list(plain.glob("*/HHA*"))
    full = s.generate(spec, tmp_path / "full", progress=False)
    K = s.twin_camera(spec)
    hha.write_hha(plain, K, 1.9, s.DEPTH_UNIT_M, out=tmp_path / "hha")
    for a, b in zip(
        sorted((tmp_path / "hha").glob("*/HHA_2/*.png")),
        sorted(full.glob("*/HHA_2/*.png")),
        strict=True,
    ):
        assert np.array_equal(cv2.imread(str(a)), cv2.imread(str(b)))
