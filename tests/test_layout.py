"""The reader of the real on-disk layout, on small data sets the tests write."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import scipy.io
from helpers import SEQS, H, W, make_dataset, object_struct, write_frame

from trip_exp.data import DataError, discover, iter_frames, read_frame


def test_discovers_sequences_and_pairs_files_by_index(dataset):
    root, files = dataset
    seqs = discover(root)
    assert [s.name for s in seqs] == sorted(SEQS)
    ground = next(s for s in seqs if s.name == SEQS[0])
    assert [f.index for f in ground.frames] == ["0100-1", "0115-2", "0130-3"]
    f = ground.frames[1]
    assert f.colour == files[SEQS[0]][1]["colour"]
    assert f.depth == files[SEQS[0]][1]["depth"]
    assert f.label == files[SEQS[0]][1]["label"]
    assert f.hha == {}  # HHA folders are optional


def test_any_number_of_sequences(tmp_path):
    make_dataset(tmp_path, frames=(1, 1))
    assert len(discover(tmp_path)) == 2


def test_reads_a_frame_with_object_struct(dataset):
    root, _ = dataset
    frame = read_frame(discover(root)[0].frames[0], depth_unit_m=0.001)
    assert frame.colour.shape == (H, W, 3) and frame.colour.dtype == np.uint8
    assert frame.depth.dtype == np.float32
    assert frame.depth[0, 0] == 0.0 and 0.5 <= frame.depth[5, 5] <= 4.5
    assert frame.labels.sum() == 12 + 8
    assert frame.objects.shape == (2, H, W)
    assert frame.objects[0, 2:5, 3:7].all() and frame.objects[0].sum() == 12
    assert frame.objects[1].sum() == 8


def test_depth_unit_is_applied(tmp_path):
    depth = np.full((H, W), 1234, np.uint16)
    write_frame(tmp_path / "a", "0001-1", "1", depth_mm=depth)
    write_frame(tmp_path / "b", "0001-1", "1")
    f = discover(tmp_path)[0].frames[0]
    assert read_frame(f, 0.001).depth[3, 3] == pytest.approx(1.234)
    assert read_frame(f, 0.0001).depth[3, 3] == pytest.approx(0.1234)


def test_object_masks_found_by_shape_in_a_stacked_array(tmp_path):
    seq = tmp_path / "a"
    paths = write_frame(seq, "0001-1", "1")
    write_frame(tmp_path / "b", "0001-1", "1")
    labels = scipy.io.loadmat(paths["label"])["binary_labels"]
    stack = np.zeros((H, W, 3), np.uint8)
    stack[1, 1, 0] = stack[5, 5, 1] = stack[9, 9, 2] = 1
    scipy.io.savemat(
        paths["label"], {"binary_labels": labels, "objects": {"a": "x", "b": 1.0, "masks": stack}}
    )
    frame = read_frame(discover(tmp_path)[0].frames[0], 0.001)
    assert frame.objects.shape == (3, H, W)
    assert [m.sum() for m in frame.objects] == [1, 1, 1]


def test_connected_components_without_object_masks(tmp_path):
    a = np.zeros((H, W), bool)
    a[1:3, 1:3] = True
    b = np.zeros((H, W), bool)
    b[7:9, 9:12] = True
    c = np.zeros((H, W), bool)
    c[4, 14] = True
    write_frame(tmp_path / "a", "0001-1", "1", masks=[a, b, c], struct=False)
    write_frame(tmp_path / "b", "0001-1", "1")
    frame = read_frame(discover(tmp_path)[0].frames[0], 0.001)
    assert sorted(m.sum() for m in frame.objects) == [1, 4, 6]


def test_hha_read_when_present(tmp_path):
    make_dataset(tmp_path, frames=(1, 1), hha=True)
    f = discover(tmp_path)[0].frames[0]
    assert set(f.hha) == {"HHA"}
    assert read_frame(f, 0.001, hha_dirs=["HHA"]).hha["HHA"].shape == (H, W, 3)
    with pytest.raises(DataError, match="no HHA_2 image .*colourimg_0100-1"):
        read_frame(f, 0.001, hha_dirs=["HHA_2"])


# --- bad input: one message naming the file -----------------------------------------------------


def read_all(root, **kw):
    return list(iter_frames(discover(root), 0.001, **kw))


def test_missing_root(tmp_path):
    with pytest.raises(DataError, match="nowhere.*does not exist"):
        discover(tmp_path / "nowhere")


def test_root_without_sequences(tmp_path):
    with pytest.raises(DataError, match="no sequences"):
        discover(tmp_path)


@pytest.mark.parametrize("sub", ["depth", "labels"])
def test_missing_sub_folder(dataset, sub):
    root, _ = dataset
    shutil.rmtree(root / SEQS[1] / sub)
    with pytest.raises(DataError, match=f"{SEQS[1]} has no '{sub}/' folder"):
        discover(root)


def test_colour_frame_without_label(dataset):
    root, files = dataset
    files[SEQS[0]][1]["label"].unlink()
    with pytest.raises(DataError, match=r"colourimg_0115-2_1470960501\.png has no label file"):
        read_all(root)


def test_unreadable_png(dataset):
    root, files = dataset
    files[SEQS[2]][0]["colour"].write_bytes(b"this is not a png")
    with pytest.raises(DataError, match=r"cannot decode .*colourimg_0100-1.*\.png"):
        read_all(root)


def test_truncated_png(dataset):
    root, files = dataset
    path = files[SEQS[0]][2]["depth"]
    path.write_bytes(path.read_bytes()[:-30])
    with pytest.raises(DataError, match=r"depthimg_0130-3_1470960502\.png: not a PNG or truncated"):
        read_all(root)


def test_mat_without_binary_labels(dataset):
    root, files = dataset
    path = files[SEQS[1]][0]["label"]
    scipy.io.savemat(path, {"labels": np.zeros((H, W), np.uint8)})
    with pytest.raises(
        DataError, match=r"objects\.mat has no 'binary_labels' \(variables: labels\)"
    ):
        read_all(root)


def test_corrupt_mat(dataset):
    root, files = dataset
    files[SEQS[1]][0]["label"].write_bytes(b"\x00" * 50)
    with pytest.raises(DataError, match=r"cannot read label file .*colourimg_0100-1"):
        read_all(root)


def test_modalities_of_different_sizes(tmp_path):
    paths = write_frame(tmp_path / "a", "0001-1", "1")
    write_frame(tmp_path / "b", "0001-1", "1")
    write_frame(tmp_path / "c", "0001-1", "1", size=(H, W + 2))
    (tmp_path / "a" / "depth" / paths["depth"].name).write_bytes(
        (tmp_path / "c" / "depth" / "depthimg_0001-1_1.png").read_bytes()
    )
    with pytest.raises(
        DataError,
        match=rf"differ in size: .*colourimg_0001-1_1.png {H}x{W}, "
        rf"depthimg_0001-1_1.png {H}x{W + 2}",
    ):
        read_all(tmp_path)


def test_depth_with_colour_channels(dataset):
    root, files = dataset
    files[SEQS[0]][0]["depth"].write_bytes(files[SEQS[0]][0]["colour"].read_bytes())
    with pytest.raises(DataError, match="depthimg_0100-1.* has 3 channel"):
        read_all(root)


def test_skip_bad_frames_with_one_warning(dataset):
    root, files = dataset
    files[SEQS[0]][1]["label"].unlink()
    files[SEQS[2]][0]["colour"].write_bytes(b"junk")
    with pytest.warns(UserWarning) as caught:
        frames = read_all(root, on_bad_frame="skip")
    assert len(frames) == 7 - 2
    assert len(caught) == 1
    text = str(caught[0].message)
    assert "skipped 2 bad frame(s)" in text and "0115-2" in text and "0100-1" in text


# --- the inspect command --------------------------------------------------------------------


def run_data(*args):
    return subprocess.run(
        [sys.executable, "-m", "trip_exp.data", *args], capture_output=True, text=True
    )


def test_inspect_json(dataset):
    root, _ = dataset
    proc = run_data("inspect", str(root), "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert list(out) == ["sequences"]
    first = out["sequences"][0]
    assert list(first) == [
        "name",
        "frames",
        "objects",
        "trip_fraction",
        "missing_depth_fraction",
        "height",
        "width",
    ]
    assert first["name"] == SEQS[0] and first["frames"] == 3 and first["objects"] == 6
    assert first["trip_fraction"] == pytest.approx(20 / (H * W))
    assert first["missing_depth_fraction"] == pytest.approx(4 / (H * W))
    assert (first["height"], first["width"]) == (H, W)


def test_inspect_broken_data_set_exits_non_zero(dataset):
    root, files = dataset
    files[SEQS[1]][1]["label"].unlink()
    proc = run_data("inspect", str(root))
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines()[-1].startswith("error: colour frame")
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("colour", [None, "Colour", "color"])
def test_a_sequence_without_its_colour_folder_is_named_not_dropped(dataset, colour):
    """Dropped silently, the by-floor cross-validation would have one fold fewer."""
    root, _ = dataset
    seq = root / SEQS[1]
    if colour is None:
        shutil.rmtree(seq / "colour")
    else:
        (seq / "colour").rename(seq / colour)
    with pytest.raises(DataError, match=f"{SEQS[1]} has no 'colour/' folder") as err:
        discover(root)
    assert "\n" not in str(err.value)
    (root / "notes").mkdir()  # a folder that is no sequence at all is not one
    (root / ".git" / "depth").mkdir(parents=True)


def test_folders_that_are_no_sequence_are_ignored(dataset):
    root, _ = dataset
    (root / "notes").mkdir()
    (root / ".dvc" / "labels").mkdir(parents=True)
    assert [s.name for s in discover(root)] == sorted(SEQS)


def test_eight_bit_depth_is_refused_unless_its_unit_is_given(tmp_path):
    write_frame(tmp_path / "a", "0001-1", "1", depth_mm=np.full((H, W), 200, np.uint8))
    f = discover(tmp_path)[0].frames[0]
    with pytest.raises(DataError, match=r"depthimg_0001-1_1.png is 8-bit depth.*depth8_unit_m"):
        read_frame(f, 0.001)
    assert read_frame(f, 0.001, depth8_unit_m=0.02).depth[3, 3] == pytest.approx(4.0)
    with pytest.raises(DataError, match="8-bit depth"):
        read_all(tmp_path)
    assert read_all(tmp_path, depth8_unit_m=0.02)[0].depth.max() == pytest.approx(4.0)


def test_negative_label_values_are_refused(tmp_path):
    paths = write_frame(tmp_path / "a", "0001-1", "1", struct=False)
    labels = np.zeros((H, W), np.int16)
    labels[2:4, 2:4] = -1
    scipy.io.savemat(paths["label"], {"binary_labels": labels})
    with pytest.raises(DataError, match=r"_objects.mat has negative values \(min -1\)"):
        read_frame(discover(tmp_path)[0].frames[0], 0.001)


def test_objects_of_the_wrong_shape_are_refused_not_replaced(tmp_path):
    """Falling back to connected components would silently change the object detection rate."""
    paths = write_frame(tmp_path / "a", "0001-1", "1")
    labels = scipy.io.loadmat(paths["label"])["binary_labels"]
    wrong = np.zeros((W, H), np.uint8)  # transposed masks
    wrong[3:5, 2:4] = 1
    scipy.io.savemat(paths["label"], {"binary_labels": labels, "objects": object_struct([wrong])})
    with pytest.raises(DataError, match=rf"'objects' in .* shape \({W}, {H}\).*\({H}, {W}\)"):
        read_frame(discover(tmp_path)[0].frames[0], 0.001)


def test_empty_objects_fall_back_to_connected_components(tmp_path):
    paths = write_frame(tmp_path / "a", "0001-1", "1")
    labels = scipy.io.loadmat(paths["label"])["binary_labels"]
    scipy.io.savemat(paths["label"], {"binary_labels": labels, "objects": np.zeros((0, 0))})
    assert read_frame(discover(tmp_path)[0].frames[0], 0.001).objects.shape[0] == 2
