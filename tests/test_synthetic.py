"""The synthetic twin: physics of the labels and the depth sensor, determinism, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from trip_exp.data import discover, read_frame
from trip_exp.data import twin as s
from trip_exp.data.hha import kinect2_matrix

H, W = 270, 480


def empty_scene(*materials: s.Material) -> tuple[s.Scene, list[int]]:
    scene = s.Scene(
        room=(-6, 6, -2, 14, 2.8),
        materials=[
            s.Material((0.5, 0.5, 0.5), s.CONCRETE),
            s.Material((0.6,) * 3),
            s.Material((0.7,) * 3),
        ],
        objects=[],
        lights=[s.Light(np.array([0, 2.7, 3.0]), np.array([1.0, 1, 1]), 9.0)],
        ambient=0.2,
        noise_tiles=s.sensor._noise_tiles(np.random.default_rng(0)),
    )
    return scene, [scene.add_material(m) for m in materials]


def camera(height=H, width=W, pitch=30):
    return s.look(
        (0, 1.8, 0), 0.0, np.radians(pitch), 0.0, kinect2_matrix(height, width), height, width
    )


def test_lying_ladder_is_a_hazard_standing_one_of_the_same_colour_is_not():
    scene, (alu,) = empty_scene(s.Material((0.75, 0.76, 0.78), s.METAL, 0.55, 0.6))
    scene.objects.append(s.ladder(-0.9, 3.2, 0.2, 0.0, alu, pose="lying", length=2.0))
    scene.objects.append(s.ladder(1.0, 3.4, 0.0, 0.0, alu, pose="standing", length=2.0))
    r = s.render(scene, camera(pitch=25))
    labels, masks, kinds = s.label(scene, r)
    lying, standing = (r.object_id == 0), (r.object_id == 1)
    assert lying.sum() > 200 and standing.sum() > 200  # both clearly visible
    assert scene.objects[0].material == scene.objects[1].material  # same colour
    assert scene.objects[0].top < 0.1 and scene.objects[1].top > 1.5
    assert kinds == ["ladder"] and len(masks) == 1
    assert (masks[0] == lying).all()  # the hazard's visible pixels, no more
    assert labels[lying].all() and not labels[standing].any()
    assert labels.sum() == lying.sum()


def test_only_visible_pixels_are_labelled():
    scene, (wood, grey) = empty_scene(
        s.Material((0.6, 0.45, 0.3), s.WOOD), s.Material((0.4, 0.4, 0.45), s.METAL)
    )
    scene.objects.append(s.pallets(0.0, 4.0, 0.0, 0.0, wood, count=1))
    bare = s.render(scene, camera())
    scene.objects.append(s.pillar(0.0, 3.0, 2.8, grey, side=0.5))  # in front of the pallet
    hidden = s.render(scene, camera())
    _, masks, _ = s.label(scene, hidden)
    assert 0 < masks[0].sum() < (bare.object_id == 0).sum()
    assert not (masks[0] & (hidden.object_id == 1)).any()


@pytest.mark.parametrize(("count", "hazard"), [(1, True), (3, True), (4, False)])
def test_pallet_stacks_follow_the_half_metre_rule(count, hazard):
    assert s.pallets(0, 0, 0, 0.0, 0, count=count).hazard is hazard


def test_things_on_a_trestle_are_not_hazards_on_the_floor_they_are():
    assert s.pipe(0, 0, 0, 0.0, 0, radius=0.05).hazard
    assert not s.pipe(0, 0, 0, 0.85, 0, radius=0.05).hazard
    assert s.bucket(0, 0, 0, 0.0, 0).hazard and not s.bucket(0, 0, 0, 0.9, 0).hazard
    assert not s.trestle(0, 0, 0, 0.0, 0).hazard


def test_thin_cable_is_lost_in_depth_but_seen_in_colour_a_bucket_is_not():
    def frame(add):
        scene, (orange,) = empty_scene(s.Material((0.85, 0.45, 0.05), s.RUBBER))
        if add:
            add(scene, orange)
        cam = camera()
        r = s.render(scene, cam)
        return (
            r,
            s.sense_depth(scene, r, np.random.default_rng(5)),
            s.shade(scene, cam, r, np.random.default_rng(5)),
        )

    r0, d0, c0 = frame(None)
    for add, lost in [
        (
            lambda sc, m: sc.objects.append(
                s.cable(
                    -1.0, 3.0, np.pi / 2, 0.0, m, np.random.default_rng(1), length=2.0, radius=0.008
                )
            ),
            True,
        ),
        (lambda sc, m: sc.objects.append(s.bucket(-0.3, 3.0, 0.0, 0.0, m)), False),
    ]:
        r, d, c = frame(add)
        obj = (r.object_id == 0) & (d > 0) & (d0 > 0)
        assert obj.sum() > 50
        sensed = np.abs(d - d0)[obj].mean()
        noise = s.depth_noise_sigma(r.depth[obj]).mean()
        assert np.abs(c.astype(int) - c0)[obj].mean() > 20  # visible in colour
        assert bool(sensed < noise) is lost, (sensed, noise)


def test_kinect_range_and_holes():
    spec = s.TwinSpec(seed=3, height=135, width=240, frames=(2, 2, 2, 2))
    colour, depth, labels, masks, kinds, cam = s.render_frame(spec, 0, 1)
    valid = depth[depth > 0]
    assert valid.min() >= 0.5 and valid.max() <= 4.5
    assert 0 < (depth == 0).mean() < 1
    assert colour.shape == (135, 240, 3) and colour.dtype == np.uint8
    assert cam.position[1] == pytest.approx(1.8, abs=0.1)  # a tripod at about 1.8 m
    assert cam.K[0, 0] == pytest.approx(1060 * 240 / 1920)


def test_floors_differ_in_look():
    spec = s.TwinSpec(height=68, width=120, frames=(3, 3, 3, 3))
    floor_colour = []
    for floor in range(4):
        scene = s.floor_scene(spec, floor)
        floor_colour.append(np.array(scene.materials[0].albedo))
    gaps = [np.abs(a - b).max() for i, a in enumerate(floor_colour) for b in floor_colour[i + 1 :]]
    assert min(gaps) > 0.05


def synth(out, *args):
    cmd = [sys.executable, "-m", "trip_exp.data", "synth", "--out", str(out), *args]
    return subprocess.run(cmd, capture_output=True, text=True)


def tree_bytes(root):
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_same_seed_same_bytes_different_seed_different(tmp_path):
    args = ["--height", "40", "--width", "64", "--frames", "2,2,3,1"]
    s.generate(s.TwinSpec(7, 40, 64, (2, 2, 3, 1)), tmp_path / "a", progress=False)
    assert synth(tmp_path / "b", "--seed", "7", "--jobs", "2", *args).returncode == 0
    assert synth(tmp_path / "c", "--seed", "8", *args).returncode == 0
    a, b, c = (tree_bytes(tmp_path / x) for x in "abc")
    assert (
        len(a) == 8 * 5 + 4 * 2 + 1
    )  # 8 frames x (colour, depth, labels, HHA, HHA_2), hha.json, twin.json
    assert a == b
    assert a.keys() == c.keys() and a != c


@pytest.mark.slow  # 9 s; the fast suite renders twins elsewhere (test_twin_bytes.py)
def test_synth_then_inspect_default_frames(tmp_path):
    out = tmp_path / "twin"
    proc = synth(out, "--height", "68", "--width", "120", "--preview", "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    proc = subprocess.run(
        [sys.executable, "-m", "trip_exp.data", "inspect", str(out), "--json"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    seqs = json.loads(proc.stdout)["sequences"]
    assert [q["name"] for q in seqs] == list(s.SEQUENCES)
    assert [q["frames"] for q in seqs] == [30, 32, 40, 16]
    for q in seqs:
        assert q["objects"] > 0
        assert 0.01 <= q["trip_fraction"] <= 0.15
        assert q["missing_depth_fraction"] > 0
        assert (q["height"], q["width"]) == (68, 120)
    sheets = sorted((out / "preview").glob("*.png"))
    assert [p.stem for p in sheets] == list(s.SEQUENCES)


def test_label_files_hold_object_masks_the_reader_finds(tmp_path):
    spec = s.TwinSpec(1, 60, 96, (2, 1, 1, 1))
    s.generate(spec, tmp_path / "t", progress=False)
    frames = [read_frame(f, s.DEPTH_UNIT_M) for q in discover(tmp_path / "t") for f in q.frames]
    assert sum(len(f.objects) for f in frames) > 0
    for f in frames:
        union = f.objects.any(0) if len(f.objects) else np.zeros(f.shape, bool)
        assert (union == (f.labels > 0)).all()


def test_existing_output_is_not_overwritten_without_force(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "keep.txt").write_text("mine")
    proc = synth(tmp_path / "x", "--height", "32", "--width", "48", "--frames", "1,1,1,1")
    assert proc.returncode != 0 and "pass --force" in proc.stderr
    assert (tmp_path / "x" / "keep.txt").read_text() == "mine"


def test_bad_spec_is_one_clear_error(tmp_path):
    proc = synth(tmp_path / "y", "--frames", "3,3")
    assert proc.returncode != 0
    assert proc.stderr.strip() == "error: frames must be 4 positive counts, got (3, 3)"


def test_an_interrupted_render_leaves_no_half_twin(tmp_path, monkeypatch):
    """Ctrl-C while rendering removes the partial folder; one of a process that is gone
    (SIGKILL) is removed by the next render."""
    done = []

    def interrupted(task):
        if len(done) == 3:
            raise KeyboardInterrupt
        done.append(task)
        return real(task)

    real = s.writer._frame_task
    monkeypatch.setattr(s.writer, "_frame_task", interrupted)
    with pytest.raises(KeyboardInterrupt):
        s.generate(s.TwinSpec(0, 40, 64, (2, 2, 2, 2)), tmp_path / "twin", progress=False)
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(s.writer, "_frame_task", real)
    gone = subprocess.Popen(["true"])
    gone.wait()
    (tmp_path / f"twin.partial-{gone.pid}" / "colour").mkdir(parents=True)
    s.generate(s.TwinSpec(0, 40, 64, (1, 1, 1, 1)), tmp_path / "twin", progress=False)
    assert [p.name for p in tmp_path.iterdir()] == ["twin"]
