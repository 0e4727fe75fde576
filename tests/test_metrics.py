"""Streaming threshold metrics against a direct per-threshold computation, and the evaluate
command on written prediction files."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from helpers import H, W, make_dataset

from trip_exp.scoring.metrics import (
    METRICS,
    THRESHOLDS,
    Scores,
    average,
    in_percent,
    object_pixels,
    operating_points,
    threshold_index,
)


def direct(frames, t):
    """The authors' metrics at one threshold, by brute force."""
    tp = fp = fn = det = n_obj = 0
    for prob, labels, objects in frames:
        pred = prob >= t
        gt = labels.astype(bool)
        tp += int((pred & gt).sum())
        fp += int((pred & ~gt).sum())
        fn += int((~pred & gt).sum())
        for m in objects:
            n_obj += 1
            det += bool(pred[m].any())
    p = tp / (tp + fp) if tp + fp else 1.0
    r = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * p * r / (p + r) if p + r else 0.0
    iou = tp / (tp + fp + fn) if tp + fp + fn else 0.0
    return {"precision": p, "recall": r, "f1": f1, "trip_iou": iou, "trip_obj_det": det / n_obj}


def random_frames(seed=0, n=3, shape=(20, 30)):
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(n):
        labels = np.zeros(shape, np.uint8)
        masks = []
        for _ in range(3):
            y, x = rng.integers(0, shape[0] - 5), rng.integers(0, shape[1] - 5)
            m = np.zeros(shape, bool)
            m[y : y + 4, x : x + 5] = True
            labels[m] = 1
            masks.append(m)
        prob = rng.random(shape).astype(np.float32)
        # probabilities sitting exactly on grid values and their float32 neighbours
        prob.flat[:40] = THRESHOLDS[rng.integers(0, 1001, 40)].astype(np.float32)
        prob.flat[40:60] = np.nextafter(prob.flat[:20], np.float32(1))
        prob.flat[60:80] = np.nextafter(prob.flat[20:40], np.float32(0))
        prob.flat[80:82] = [0.0, 1.0]
        frames.append((prob, labels, np.stack(masks)))
    return frames


def test_every_grid_threshold_equals_the_direct_computation():
    frames = random_frames()
    scores = Scores()
    for f in frames:
        scores.add(*f)
    curves = scores.curves()
    for i in range(0, len(THRESHOLDS), 7):
        want = direct(frames, THRESHOLDS[i])
        for metric, value in want.items():
            assert curves[metric][i] == pytest.approx(value, abs=1e-12), (metric, i)


def test_an_object_seen_by_one_pixel_counts_until_that_pixels_probability():
    labels = np.zeros((6, 6), np.uint8)
    labels[1:4, 1:4] = 1
    obj = labels.astype(bool)[None]
    prob = np.full((6, 6), 0.1)  # float64: float32(0.7) lies just below the 0.7 threshold
    prob[2, 2] = 0.7  # the object's only confident pixel
    curves = Scores().add(prob, labels, obj).curves()
    i_07 = int(np.searchsorted(THRESHOLDS, 0.7))
    assert curves["trip_obj_det"][i_07] == 1.0
    assert curves["trip_obj_det"][i_07 + 1] == 0.0
    assert curves["recall"][i_07] == pytest.approx(1 / 9)
    assert curves["precision"][i_07] == 1.0
    assert curves["recall"][0] == 1.0 and curves["precision"][0] == pytest.approx(9 / 36)


def test_object_indices_score_like_masks_and_memory_is_constant():
    frames = random_frames(1)
    by_mask, by_index = Scores(), Scores()
    for prob, labels, objects in frames:
        by_mask.add(prob, labels, objects)
        by_index.add(prob, labels, object_pixels(objects))
    assert np.array_equal(by_mask.objects, by_index.objects)
    one = Scores()
    one.add(*frames[0][:2], frames[0][2])
    sizes = [(s.pixels.nbytes, s.objects.nbytes) for s in (one, by_mask)]
    assert sizes[0] == sizes[1]  # fixed-size histograms, whatever the number of frames


def test_threshold_index_agrees_with_comparisons_at_every_grid_value():
    t = THRESHOLDS
    cands = np.concatenate([t, np.nextafter(t, 0), np.nextafter(t, 1)]).clip(0, 1)
    for values in (cands, cands.astype(np.float32)):
        want = (values[:, None].astype(np.float64) >= t[None]).sum(1) - 1
        assert np.array_equal(threshold_index(values), want)


def test_operating_points_and_fold_average():
    frames = random_frames(2)
    a = Scores().add(*frames[0]).curves()
    b = Scores().add(*frames[1]).curves()
    mean = average([a, b])
    assert np.allclose(mean["f1"], (a["f1"] + b["f1"]) / 2)
    pts = operating_points(mean)
    best = int(np.argmax(mean["f1"]))
    assert pts["max_f1"]["threshold"] == THRESHOLDS[best]
    assert pts["max_f1"]["recall"] == pytest.approx(mean["recall"][best])
    assert pts["at_0.5"]["threshold"] == 0.5


# --- python -m trip_exp.scoring.evaluate ----------------------------------------------------------


def write_predictions(root, pred_dir, value_of=lambda labels: labels * 0.8 + 0.1):
    import scipy.io

    for label in sorted(root.glob("*/labels/*.mat")):
        labels = scipy.io.loadmat(label)["binary_labels"]
        out = pred_dir / label.parents[1].name / label.name.replace("_objects.mat", ".npy")
        out.parent.mkdir(parents=True, exist_ok=True)
        np.save(out, np.asarray(value_of(labels), np.float32))


def evaluate(*args):
    return subprocess.run(
        [sys.executable, "-m", "trip_exp.scoring.evaluate", *map(str, args)],
        capture_output=True,
        text=True,
    )


def test_evaluate_json_on_perfect_predictions(tmp_path):
    root = tmp_path / "K2"
    make_dataset(root)
    write_predictions(root, tmp_path / "pred")
    proc = evaluate(tmp_path / "pred", root, "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out) == {"max_f1", "at_0.5", "curves"}
    for point in ("max_f1", "at_0.5"):
        assert out[point]["f1"] == 1.0 and out[point]["trip_obj_det"] == 1.0
    assert set(out["curves"]) == {
        "threshold",
        "precision",
        "recall",
        "f1",
        "trip_iou",
        "trip_obj_det",
    }
    assert len(out["curves"]["threshold"]) >= 1000
    assert all(0 <= v <= 1 for v in out["curves"]["precision"])
    table = evaluate(tmp_path / "pred", root)
    assert "max_f1" in table.stdout and "7 frames" in table.stdout


def test_evaluate_does_not_import_torch():
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, trip_exp.scoring.evaluate; print('torch' in sys.modules)",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.stdout.strip() == "False"


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("missing", "prediction(s) missing"),
        ("extra", "without a labelled frame"),
        ("size", "its frame is (12, 16)"),
        ("range", "outside [0, 1]"),
        ("nan", "NaN"),
        ("int", "need float"),
        ("empty", "cannot read prediction"),
        ("small label", "its frame"),
    ],
)
def test_evaluate_bad_predictions_name_the_file(tmp_path, damage, message):
    root = tmp_path / "K2"
    make_dataset(root)
    pred = tmp_path / "pred"
    write_predictions(root, pred)
    victim = sorted(pred.glob("*/*.npy"))[2]
    if damage == "missing":
        victim.unlink()
    elif damage == "extra":
        np.save(victim.parent / "colourimg_9999-9_1.npy", np.zeros((H, W), np.float32))
        victim = victim.parent / "colourimg_9999-9_1.npy"
    elif damage == "size":
        np.save(victim, np.zeros((H + 1, W), np.float32))
    elif damage == "range":
        np.save(victim, np.full((H, W), 1.5, np.float32))
    elif damage == "nan":
        np.save(victim, np.full((H, W), np.nan, np.float32))
    elif damage == "int":
        np.save(victim, np.zeros((H, W), np.int64))
    elif damage == "empty":
        victim.write_bytes(b"")
    elif damage == "small label":  # blamed on the label file, not on the prediction
        import scipy.io

        label = next(root.glob(f"*/labels/{victim.stem}_objects.mat"))
        scipy.io.savemat(label, {"binary_labels": np.zeros((H - 2, W), np.uint8)})
        np.save(victim, np.zeros((H - 2, W), np.float32))
        victim = label
    proc = evaluate(pred, root)
    assert proc.returncode == 2
    assert message in proc.stderr and victim.name in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_per_frame_statistics_rebuild_any_resample_exactly():
    from trip_exp.scoring.metrics import frame_stats, scores_of

    rng = np.random.default_rng(4)
    frames = []
    for _ in range(5):
        labels = (rng.random((9, 11)) < 0.2).astype(np.uint8)
        mask = np.zeros((1, 9, 11), bool)
        mask[0, 2:4, 3:6] = True
        frames.append((rng.random((9, 11)).astype(np.float32), labels, mask))
    singles = [Scores().add(p, lab, m) for p, lab, m in frames]
    stats = frame_stats(singles)
    whole = Scores()
    for p, lab, m in frames:
        whole.add(p, lab, m)
    for key, value in whole.curves().items():
        assert np.array_equal(scores_of(stats).curves()[key], value), key
    resample = Scores()
    for i in (0, 0, 3, 4, 4):  # frame 0 and 4 twice, 1 and 2 left out
        resample.add(*frames[i])
    weights = np.array([2, 0, 0, 1, 2])
    for key, value in resample.curves().items():
        assert np.array_equal(scores_of(stats, weights).curves()[key], value), key


def test_in_percent_scales_every_quality_metric_and_nothing_else():
    """An approach run logs `<m>`, `<m>_at_0.5`, `<m>.<fold>` and `trivial_<m>`: all percent
    (the `_at_0.5` ones stayed fractions once); thresholds, losses and times are not metrics."""
    values = {}
    for m in METRICS:
        values |= {m: 0.25, f"{m}_at_0.5": 0.25, f"{m}.floor2": 0.25, f"trivial_{m}": 0.25}
    other = {"threshold": 0.25, "val_loss": 0.25, "train_seconds": 0.25, "threshold_at_0.5": 0.5}
    scaled = in_percent(values | other)
    assert {k: scaled[k] for k in values} == {k: 25.0 for k in values}
    assert {k: scaled[k] for k in other} == other
