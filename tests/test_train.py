"""Training: Caffe's parameter groups and update, summed vs mean loss, best snapshot, NaN stop,
and determinism of a whole fold on the smoke profile."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from trip_exp.approaches.early import EarlyFusion
from trip_exp.approaches.mid import MidFusion
from trip_exp.config import CONF_DIR
from trip_exp.data.dataset import Sample
from trip_exp.models import FCN32s
from trip_exp.training.loop import (
    OptimiserSettings,
    TrainingError,
    TrainSettings,
    make_optimiser,
    param_groups,
    train,
    validate,
)

WIDTH = 1 / 32


def config(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", ["profile=smoke", *overrides])


def settings(*overrides) -> TrainSettings:
    return TrainSettings.from_config(config(*overrides))


def sample(seed: int, size=(24, 32), channels=(3,)) -> Sample:
    g = torch.Generator().manual_seed(seed)
    target = torch.zeros(size, dtype=torch.long)
    target[5:12, 8:20] = 1
    labels = target.numpy().astype(np.uint8)
    return Sample(
        key=("seq", str(seed)),
        stem=f"colourimg_{seed}",
        inputs=[torch.randn(c, *size, generator=g) for c in channels],
        target=target,
        labels=labels,
        objects=labels.astype(bool)[None],
        depth_valid=np.ones(size, bool),
    )


def test_caffe_groups_multipliers_bias_rate_and_decay():
    over = ["optimiser=sgd_caffe", "optimiser.final_lr_mult=10", "optimiser.first_lr_mult=4"]
    opt = settings(*over).optimiser
    early = EarlyFusion(3, WIDTH)
    groups = {g["name"]: g for g in param_groups(early, opt, 1e-10, 5e-4)}
    assert groups["final.weight"]["lr"] == pytest.approx(1e-9)
    assert groups["final.bias"]["lr"] == pytest.approx(2e-9)
    assert groups["first.weight"]["lr"] == pytest.approx(4e-10)
    assert (
        groups["base.bias"]["weight_decay"] == 0 and groups["base.weight"]["weight_decay"] == 5e-4
    )
    assert groups["first.weight"]["names"] == ["conv1_1.weight"]
    names = [n for g in groups.values() for n in g["names"]]
    assert "upscore.weight" not in names  # frozen
    mid = MidFusion("hha", 3, WIDTH)
    mid_groups = {g["name"]: g for g in param_groups(mid, opt, 1e-10, 5e-4)}
    assert set(mid_groups["shared.weight"]["names"]) == {"fc6.weight", "fc7.weight"}
    assert mid_groups["final.weight"]["names"] == ["score_fr.weight"]
    assert "rgb.fc6.weight" not in mid_groups["shared.weight"]["names"]


def test_sgd_step_is_caffes_update():
    net = FCN32s(3, WIDTH)
    opt = make_optimiser(net, settings("optimiser=sgd_caffe", "optimiser.lr=0.01").optimiser, 1)
    w0 = net.conv2_1.weight.detach().clone()
    v = torch.zeros_like(w0)
    for _ in range(2):
        opt.zero_grad()
        net(torch.randn(1, 3, 24, 24)).mean().backward()
        g = net.conv2_1.weight.grad.detach().clone()
        v = 0.99 * v + 0.01 * (g + 5e-4 * w0)  # Caffe: v = mu v + lr (g + wd w); w -= v
        w0 = w0 - v
        opt.step()
    assert torch.allclose(net.conv2_1.weight, w0, rtol=1e-5, atol=1e-7)


def test_mean_loss_with_scaled_rate_takes_the_summed_steps():
    train_set, val = [sample(1), sample(2)], [sample(3)]
    summed = settings("optimiser=sgd_caffe", "optimiser.lr=1e-6", "train.iterations=4")
    mean = settings(
        "optimiser=sgd_caffe", "optimiser.lr=1e-6", "optimiser.loss=mean", "train.iterations=4"
    )
    torch.manual_seed(0)
    a = FCN32s(3, WIDTH, dropout=0.0)
    b = copy.deepcopy(a)
    train(a, train_set, val, summed, seed=0, progress=False)
    train(b, train_set, val, mean, seed=0, progress=False)
    for (name, pa), pb in zip(a.named_parameters(), b.parameters(), strict=True):
        assert torch.allclose(pa, pb, rtol=1e-4, atol=1e-6), name


def test_best_validation_snapshot_is_kept():
    how = settings("train.iterations=12", "train.val_every=2")
    torch.manual_seed(0)
    net = FCN32s(3, WIDTH)
    val = [sample(7), sample(8)]
    result = train(net, [sample(1), sample(2), sample(3)], val, how, seed=0, progress=False)
    its, losses = zip(*result.val_history, strict=True)
    assert its == (2, 4, 6, 8, 10, 12)
    assert result.best_iteration == its[int(np.argmin(losses))]
    assert validate(net, val, "mean", torch.device("cpu"), False) == pytest.approx(
        result.best_val_loss, rel=1e-5
    )


def test_nan_loss_stops_with_the_iteration():
    bad = sample(1)
    bad.inputs[0][0, 0, 0] = float("nan")
    with pytest.raises(TrainingError, match="training loss is nan at iteration 1"):
        train(FCN32s(3, WIDTH), [bad], [], settings("train.iterations=3"), seed=0, progress=False)


def test_settings_are_read_from_the_config_once_and_frozen():
    how = settings("optimiser=sgd_caffe", "optimiser.lr=1e-6", "train.iterations=5")
    assert (how.iterations, how.optimiser.name, how.optimiser.lr) == (5, "sgd_caffe", 1e-6)
    assert how.optimiser.momentum == 0.99 and how.optimiser.betas is None
    assert settings().optimiser.betas == (0.9, 0.999)  # the smoke profile's Adam
    with pytest.raises(AttributeError):
        how.iterations = 6  # frozen: what trained a net is what it says
    with pytest.raises(ValueError, match="optimiser sgd_caffe needs optimiser.momentum"):
        OptimiserSettings("sgd_caffe", 1e-6, 5e-4, "sum")


def test_smoke_fold_is_deterministic(tmp_path, monkeypatch):
    from trip_exp.pipeline.fold import load, run_fold

    monkeypatch.setenv("TRIP_EXP_DATA", str(tmp_path / "cache"))
    cfg = config("fusion=none", "modality=rgb")
    _, folds, samples = load(cfg)
    runs = [run_fold(cfg, folds[0], samples, progress=False) for _ in range(2)]
    assert runs[0].training.val_history == runs[1].training.val_history
    assert runs[0].points == runs[1].points
    for key, prob in runs[0].predictions.items():
        assert np.array_equal(prob, runs[1].predictions[key])
        assert prob.shape == samples[key].shape  # the frame's own size, not the input's
    assert len(runs[0].predictions) == len(folds[0].test)
