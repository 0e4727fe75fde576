"""K nets trained in one computation (`training.stacked`) are K nets trained one by one: same
losses with dropout off, each net its own frames, order, optimiser and best snapshot."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf

from trip_exp.approaches import build_model
from trip_exp.data.dataset import Sample
from trip_exp.tracking.runs import TRAIN_LOSS
from trip_exp.training.loop import TrainSettings, train
from trip_exp.training.stacked import train_stacked


def frames(seed: int, n: int, channels: list[int], size=(24, 40)) -> list[Sample]:
    g = torch.Generator().manual_seed(seed)
    out = []
    for i in range(n):
        target = (torch.rand(size, generator=g) > 0.7).long()
        inputs = [torch.randn(c, *size, generator=g) + target for c in channels]
        out.append(
            Sample(
                key=("seq", i),
                stem=f"f{i}",
                inputs=inputs,
                target=target,
                labels=target.numpy().astype(bool),
                objects=[],
                depth_valid=None,
            )
        )
    return out


def config(fusion: str, modality: str, channels: int, lr: float, optimiser: str, loss="sum"):
    return OmegaConf.create(
        {
            "fusion": {"name": fusion, "at": "pool5", "shared_dropout": 0.0},
            "modality": {"name": modality, "channels": channels},
            "model": {"name": "fcn32s_vgg16", "width": 1 / 32, "dropout": 0.0, "init": "msra"},
            "optimiser": {
                "name": optimiser,
                "lr": lr,
                "weight_decay": 5e-4,
                "bias_lr_mult": 2,
                "final_lr_mult": 5,
                "first_lr_mult": 4,
                "shared_lr_mult": 2,
                "momentum": 0.9,
                "betas": [0.9, 0.999],
                "loss": loss,
            },
            "train": {
                "iterations": 20,
                "val_every": 5,
                "device": "cpu",
                "amp": False,
                "channels_last": False,
                "fast_path": True,
            },
        }
    )


@pytest.mark.parametrize(
    ("fusion", "modality", "optimiser"),
    [
        ("none", "rgb", "adam"),
        ("mid", "hha", "sgd_caffe"),
        pytest.param("late_prop", "d", "adam", marks=pytest.mark.slow),  # 7 s; two above in CI
    ],
)
def test_k_nets_together_give_the_losses_of_k_nets_one_by_one(fusion, modality, optimiser):
    channels = {"rgb": 3, "d": 1, "hha": 3}[modality]
    streams = [channels] if fusion == "none" else [3, channels]
    lr = 1e-3 if optimiser == "adam" else 1e-6
    cfg = config(fusion, modality, channels, lr, optimiser)
    how = TrainSettings.from_config(cfg)
    # Different frames (and counts) per net, as the folds of an approach have.
    train_sets = [frames(10 + k, 5 + k, streams) for k in range(3)]
    val_sets = [frames(20 + k, 2, streams) for k in range(3)]
    seeds = [0, 1, 2]

    def nets():
        out = []
        for k in range(3):
            torch.manual_seed(100 + k)
            out.append(build_model(cfg))
        return out

    alone = []
    for net, tr, va, seed in zip(nets(), train_sets, val_sets, seeds, strict=True):
        alone.append((train(net, tr, va, how, seed, progress=False), net))
    together_nets = nets()
    together = train_stacked(together_nets, train_sets, val_sets, how, seeds, progress=False)

    for (one, net), both, net_together in zip(alone, together, together_nets, strict=True):
        a = torch.tensor([loss for _, loss in one.train_history])
        b = torch.tensor([loss for _, loss in both.train_history])
        assert torch.allclose(a, b, rtol=1e-3), (a, b)
        assert [i for i, _ in one.val_history] == [i for i, _ in both.val_history]
        va = torch.tensor([v for _, v in one.val_history])
        vb = torch.tensor([v for _, v in both.val_history])
        assert torch.allclose(va, vb, rtol=1e-3)
        assert one.best_iteration == both.best_iteration
        # Each layer's weights to 1 % of their norm (Adam's step is about lr x sign(g), so on
        # gradients near zero float noise moves a weight by up to a few rates: that too).
        atol = 4 * lr * 20 if optimiser == "adam" else 0.0
        together_state = net_together.state_dict()
        for name, p in net.state_dict().items():
            q = together_state[name]
            far = (p - q).abs() > atol
            assert (p - q)[far].norm() <= 1e-2 * p.norm() + 1e-12, name
    # The nets really differ (their starts, frames and orders): the check above is not trivial.
    first = [loss for _, loss in together[0].train_history]
    assert first != [loss for _, loss in together[1].train_history]


def test_nets_of_different_architectures_are_refused():
    a = build_model(config("none", "rgb", 3, 1e-3, "adam"))
    b = build_model(config("none", "d", 1, 1e-3, "adam"))
    how = TrainSettings.from_config(config("none", "rgb", 3, 1e-3, "adam"))
    tr = frames(0, 2, [3])
    with pytest.raises(ValueError, match="one architecture"):
        train_stacked([a, b], [tr, tr], [[], []], how, [0, 1], progress=False)


def test_an_approach_trains_its_folds_stacked_each_in_its_own_run(tmp_path, cache, monkeypatch):
    """`train.stack=folds`: one stacked training for the four folds, and four fold runs as
    the plain loop makes them (params, metrics, live loss history, curves, predictions)."""
    from hydra import compose, initialize_config_dir
    from mlflow import MlflowClient

    from trip_exp.app import experiment
    from trip_exp.config import CONF_DIR

    monkeypatch.setenv("TRIP_EXP_DATA", cache["TRIP_EXP_DATA"])
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    over = ["profile=smoke", "fusion=early", "modality=d", "train.stack=folds"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[*over, f"tracking.uri={uri}"])
    stacked, real = [], experiment.run_folds_stacked

    def counted(cfg, folds, *args, **kwargs):
        stacked.append([f.name for f in folds])
        return real(cfg, folds, *args, **kwargs)

    monkeypatch.setattr(experiment, "run_folds_stacked", counted)
    outcome = experiment.run(cfg, progress=False)
    assert outcome.status == "FINISHED" and len(stacked) == 1 and len(stacked[0]) == 4
    client = MlflowClient(uri)
    folds = client.search_runs(
        [outcome.experiment_id], f"tags.`mlflow.parentRunId` = '{outcome.run_id}'"
    )
    assert sorted(f.data.tags["fold"] for f in folds) == sorted(stacked[0])
    for fold in folds:
        assert fold.info.status == "FINISHED" and fold.data.tags["stacked_folds"] == "4"
        assert {"f1", "val_loss", "train_seconds"} <= set(fold.data.metrics)
        history = client.get_metric_history(fold.info.run_id, TRAIN_LOSS)
        assert [m.step for m in history] == list(range(1, int(cfg.train.iterations) + 1))
        arts = {a.path for a in client.list_artifacts(fold.info.run_id)}
        assert {"predictions.npz", "frame_stats.npz", "curves.csv", "pr_curve.png"} <= arts
    # Each fold trained on its own frames: their loss histories differ.
    losses = {
        tuple(m.value for m in client.get_metric_history(f.info.run_id, TRAIN_LOSS)) for f in folds
    }
    assert len(losses) == 4
