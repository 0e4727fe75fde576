"""Pretraining (the twin's stand-in for the NYUDv2 nets), per-modality input normalisation,
and fine-tuning from the pretrained nets."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException

from trip_exp.approaches import build_model
from trip_exp.approaches.early import EarlyFusion
from trip_exp.approaches.late_prop import LateProportional
from trip_exp.approaches.mid import MidFusion
from trip_exp.config import CONF_DIR, PROJECT_ROOT, options
from trip_exp.data import discover, iter_frames
from trip_exp.data.dataset import (
    COLOUR_MEAN_BGR,
    HHA_MEAN,
    LOG_DEPTH_MEAN,
    modality_image,
    network_input,
)
from trip_exp.data.twin import TwinSpec, generate
from trip_exp.models import FCN32s
from trip_exp.models.weights import streams
from trip_exp.pipeline.fold import start_weights
from trip_exp.pretraining import pretrain
from trip_exp.pretraining import rooms as rooms_module


def composed(*overrides, config="config"):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config, list(overrides))


@pytest.fixture(scope="module")
def twin_frames(tmp_path_factory):
    root = generate(
        TwinSpec(seed=3, height=135, width=240, frames=(2, 2, 2, 2)),
        tmp_path_factory.mktemp("twin") / "t",
        progress=False,
    )
    return list(iter_frames(discover(root), 0.001, ["HHA_2"]))


@pytest.mark.parametrize("profile", options("profile"))
def test_every_modality_reaches_the_net_as_its_pretrained_net_saw_it(profile, twin_frames):
    """unit profiles: std ~1 for every modality (the depth-scaling bug made depth 0.003);
    the paper profile: exactly Caffe's NYUDv2 preprocessing."""
    cfg = composed(f"profile={profile}")
    size = (int(cfg.data.input.height) // 2, int(cfg.data.input.width) // 2)
    for modality in ("rgb", "hha", "d"):
        x = torch.stack(
            [
                network_input(
                    modality, modality_image(f, modality, "HHA_2"), size, cfg.data.normalise
                )
                for f in twin_frames
            ]
        )
        if cfg.data.normalise == "unit":
            assert 0.5 < float(x.std()) < 2.0, (profile, modality, float(x.std()))
        else:
            first = twin_frames[0]
            image = modality_image(first, modality, "HHA_2")
            if modality == "rgb":
                caffe = image[..., ::-1] - COLOUR_MEAN_BGR
            elif modality == "hha":
                caffe = image[..., ::-1] - HHA_MEAN
            else:
                logd = np.log(np.maximum(image, 1e-3) * 1000) - LOG_DEPTH_MEAN
                caffe = np.where(image > 0, logd, 0)[..., None]
            full = network_input(modality, image, first.shape, "caffe")
            assert np.allclose(full.numpy().transpose(1, 2, 0), caffe, atol=1e-4), modality


def test_room_classes_follow_the_scene():
    frames = pretrain.render_rooms(seed=5, rooms=1, frames=2, height=60, width=96)
    assert len(frames) == 2
    for f in frames:
        assert f["colour"].shape == (60, 96, 3) and f["hha"].shape == (60, 96, 3)
        classes = set(np.unique(f["classes"]).tolist())
        assert {0, 1} <= classes  # floor and walls are always in view
        assert max(classes) < len(pretrain.CLASSES)
    # rendered once per process (every net a worker pretrains reads the same rooms) ...
    assert pretrain.render_rooms(seed=5, rooms=1, frames=2, height=60, width=96) is frames
    # ... which changes no byte: a fresh rendering is the same
    again = rooms_module._render_rooms(5, 1, 2, 60, 96, 0, False)
    for key in ("colour", "depth", "hha", "classes"):
        assert np.array_equal(again[1][key], frames[1][key]), key
    other = pretrain.render_rooms(seed=6, rooms=1, frames=1, height=60, width=96)
    assert not np.array_equal(other[0]["colour"], frames[0]["colour"])


def test_rooms_are_not_the_table_i_floors():
    """The pretraining rooms have seeds of their own: no frame equals a twin frame."""
    frames = pretrain.render_rooms(seed=0, rooms=1, frames=1, height=60, width=96)
    from trip_exp.data.twin import render_frame

    colour = render_frame(TwinSpec(seed=0, height=60, width=96), 0, 0)[0]
    assert not np.array_equal(colour, frames[0]["colour"])


@pytest.mark.slow  # 11 s: the whole command; the fast tests load and check its nets
def test_pretraining_command_writes_loadable_weights_and_a_run(tmp_path, private_mlflow_store):
    out = tmp_path / "hha.pt"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "trip_exp.pretraining.pretrain",
            "modality=hha",
            "profile=smoke",
            f"out={out}",
        ]
        + [f"hydra.run.dir={tmp_path}/run"],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    record = json.loads(out.with_suffix(".json").read_text())
    assert record["classes"] == list(pretrain.CLASSES)
    assert 0 <= record["val_miou"] <= 1 and record["spec"]["normalise"] == "unit"
    state = torch.load(out, weights_only=True)
    assert state["score_fr.weight"].shape[0] == len(pretrain.CLASSES)
    from trip_exp.tracking.provenance import file_digest
    from trip_exp.tracking.store import client_for

    client = client_for(private_mlflow_store)
    exp = client.get_experiment_by_name("trip_exp-pretrain-smoke")
    run = client.get_run(record["mlflow_run"])
    assert run.info.experiment_id == exp.experiment_id
    assert run.info.status == "FINISHED" and "val_miou" in run.data.metrics
    assert record["sha256"] == file_digest(out)
    # Bad values: one line before anything is rendered or trained (side by side, for time).
    cases = (
        ("profile.pretrain.iterations=0", "profile.pretrain.iterations must be an integer >= 1"),
        ("model.width=-1", "model.width must be a number > 0, not -1.0"),
        ("data.input.height=0", "data.input.height must be an integer >= 1, not 0"),
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "trip_exp.pretraining", "profile=smoke", value]
            + [f"hydra.run.dir={tmp_path}/bad{i}", f"out={tmp_path}/bad{i}.pt"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=PROJECT_ROOT,
        )
        for i, (value, _) in enumerate(cases)
    ]
    for i, (proc, (_, expected)) in enumerate(zip(procs, cases, strict=True)):
        _, stderr = proc.communicate()
        assert proc.returncode == 2 and stderr.startswith(f"error: {expected}"), stderr
        assert stderr.count("\n") == 1 and not (tmp_path / f"bad{i}.pt").exists()


@pytest.fixture(scope="module")
def pretrained(tmp_path_factory):
    """Both smoke nets, made in process into a private cache."""
    import os

    cache = tmp_path_factory.mktemp("cache")
    old = os.environ.get("TRIP_EXP_DATA")
    os.environ["TRIP_EXP_DATA"] = str(cache)
    both = {"rgb": "rgb", "hha": "hha"}
    paths = pretrain.ensure(
        composed("profile=smoke", "fusion=late_prop", "modality=hha"), both, False
    )
    paths |= pretrain.ensure(
        composed("profile=smoke", "fusion=none", "modality=d"), {"d": "d"}, False
    )
    yield cache, paths
    if old is None:
        os.environ.pop("TRIP_EXP_DATA")
    else:
        os.environ["TRIP_EXP_DATA"] = old


def test_twin_init_makes_once_then_reuses(pretrained):
    cache, paths = pretrained
    assert set(paths) == {"rgb", "hha", "d"}
    assert all(Path(p).parent == cache / "pretrained" for p in paths.values())
    stamps = {k: Path(p).stat().st_mtime for k, p in paths.items()}
    again = pretrain.ensure(
        composed("profile=smoke", "fusion=none", "modality=hha"), {"hha": "hha"}
    )
    assert again == {"hha": paths["hha"]}
    assert Path(paths["hha"]).stat().st_mtime == stamps["hha"]
    # Another pretraining setting is another net, never the cached one.
    other = pretrain.cache_path(composed("profile=smoke", "profile.pretrain.iterations=7"), "hha")
    assert str(other) != paths["hha"]


def test_tripnet_init_twin_makes_its_own_alexnet_and_starts_from_it(pretrained):
    """TripNet's twin-pretrained net: made on demand beside the FCNs' (never one of theirs),
    at the profile's own TripNet steps where it gives them, and every layer but fc8 of the
    fold's net comes from it."""
    cache, fcns = pretrained
    cfg = composed("profile=smoke", "model=tripnet")
    paths = start_weights(cfg)
    assert list(paths) == ["tripnet"] and paths["tripnet"] != fcns["rgb"]
    assert Path(paths["tripnet"]).name.startswith("smoke-tripnet-rgb-")
    record = json.loads(Path(paths["tripnet"]).with_suffix(".json").read_text())
    assert record["spec"]["model"]["name"] == "tripnet" and record["classes"] == list(
        pretrain.CLASSES
    )
    assert record["best_iteration"] <= int(cfg.profile.pretrain.iterations)
    state = torch.load(paths["tripnet"], weights_only=True)
    assert state["fc8.weight"].shape[0] == len(pretrain.CLASSES)
    net = build_model(cfg, paths)
    assert torch.equal(net.conv1.weight, state["conv1.weight"]) and net.fc8.out_features == 2
    # Its own steps: another cache name, and the FCNs' names do not move.
    steps = composed("profile=smoke", "model=tripnet", "profile.pretrain.tripnet.iterations=4")
    assert pretrain.settings(steps)["iterations"] == 4
    assert pretrain.cache_path(steps, "rgb") != Path(paths["tripnet"])
    assert pretrain.cache_path(composed("profile=smoke"), "rgb") == Path(fcns["rgb"])


def test_other_pretraining_code_is_another_cached_net(monkeypatch):
    """A net made by older code (train.py, models/, data/, pretrain.py) is not reused."""
    from trip_exp.tracking import provenance

    cfg = composed("profile=smoke")
    before = pretrain.cache_path(cfg, "hha")
    assert pretrain.cache_path(cfg, "hha") == before
    real = provenance.code_fingerprint
    monkeypatch.setattr(provenance, "code_fingerprint", lambda paths: real(paths)[::-1])
    assert pretrain.cache_path(cfg, "hha") != before


APPROACHES = [
    ("none", "rgb", "d"),
    ("none", "d", "d"),
    ("none", "d", "hha"),
    ("none", "hha", "d"),
    ("early", "d", "d"),
    ("early", "d", "hha"),
    ("early", "hha", "d"),
    ("mid", "hha", "d"),
    ("mid", "d", "d"),
    ("late_prop", "d", "hha"),
    ("late_prop", "hha", "d"),
]


@pytest.mark.parametrize(("fusion", "modality", "depth_from"), APPROACHES)
def test_pretrained_weights_load_by_layer_name_into_every_approach(
    pretrained, fusion, modality, depth_from
):
    """Colour, depth and HHA streams and early fusion's first layer, by Caffe layer name."""
    _, paths = pretrained
    nets = {k: torch.load(p, weights_only=True) for k, p in paths.items()}
    torch.manual_seed(0)
    over = [f"fusion={fusion}", f"modality={modality}", f"model.depth_from={depth_from}"]
    cfg = composed("profile=smoke", *over)
    model = build_model(cfg, start_weights(cfg))
    second = nets[second_name(modality, depth_from)]
    for _, stream in streams(model):
        src = nets[stream.source]
        for layer in ("conv1_2", "conv3_1", "conv5_3"):
            assert torch.equal(getattr(stream, layer).weight, src[f"{layer}.weight"]), layer
        w = stream.conv1_1.weight
        if isinstance(stream, EarlyFusion):
            extra = second["conv1_1.weight"]
            extra = extra.mean(1, keepdim=True) if modality == "d" else extra
            assert torch.equal(w[:, :3], nets["rgb"]["conv1_1.weight"])
            assert torch.allclose(w[:, 3:], extra)
        elif w.shape[1] == 1:  # depth: the depth net's, or the HHA net's averaged
            assert src is second
            assert torch.allclose(w, src["conv1_1.weight"].mean(1, keepdim=True))
        else:
            assert torch.equal(w, src["conv1_1.weight"])
        if hasattr(stream, "fc7"):
            assert torch.equal(stream.fc7.weight, src["fc7.weight"])
        if hasattr(stream, "score_fr"):  # the 2-class score layer is new
            assert stream.score_fr.weight.shape[0] == 2
    if isinstance(model, MidFusion | LateProportional):
        assert {s.source for _, s in streams(model)} == {"rgb", second_name(modality, depth_from)}


def second_name(modality, depth_from):
    return depth_from if modality == "d" else modality


def test_msra_is_one_override_away(pretrained):
    torch.manual_seed(0)
    noise = build_model(composed("profile=smoke", "fusion=none", "modality=hha", "model.init=msra"))
    _, paths = pretrained
    hha = torch.load(paths["hha"], weights_only=True)
    assert isinstance(noise, FCN32s)
    assert not torch.equal(noise.conv3_1.weight, hha["conv3_1.weight"])
    with pytest.raises(ConfigCompositionException, match="model.init=imagenet"):
        composed("profile=smoke", "model.init=imagenet")  # the schema's choice, at compose time
    with pytest.raises(ValueError, match="model.weights.rgb set, but model.init=twin"):
        build_model(
            composed("profile=smoke", "fusion=none", "modality=rgb", "model.weights.rgb=x.pt")
        )


def test_fine_tuning_from_pretrained_nets_is_deterministic(pretrained):
    from trip_exp.pipeline.fold import load, run_fold

    cfg = composed("profile=smoke", "fusion=early", "modality=hha")
    _, folds, samples = load(cfg)
    a = run_fold(cfg, folds[0], samples, progress=False)
    b = run_fold(cfg, folds[0], samples, progress=False)
    assert a.training.val_history == b.training.val_history
    for key in a.predictions:
        assert np.array_equal(a.predictions[key], b.predictions[key])


def test_the_pretraining_optimiser_is_conf_optimiser_adam_whatever_the_job_says():
    """conf/optimiser/adam.yaml at the profile's pretraining rate, without multipliers, for
    every profile (paper fine-tunes with SGD) and whatever a job that makes its nets on demand
    overrides: those overrides must not reach a net the cache shares."""
    from hydra import compose, initialize_config_dir

    from trip_exp.config import CONF_DIR
    from trip_exp.pretraining.pretrain import spec, train_settings
    from trip_exp.training.loop import OptimiserSettings

    expected = {
        "name": "adam",
        "betas": [0.9, 0.999],
        "weight_decay": 5.0e-4,
        "bias_lr_mult": 2,
        "final_lr_mult": 1,
        "first_lr_mult": 1,
        "shared_lr_mult": 1,
        "loss": "mean",
    }
    job = ["profile=cpu", "optimiser.weight_decay=0.1", "optimiser.betas=[0.5,0.5]"]
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        configs = [
            compose("pretrain", ["profile=smoke"]),
            compose("pretrain", ["profile=paper"]),
            compose("config", job),
        ]
    for cfg in configs:
        recipe = expected | {"lr": cfg.profile.pretrain.lr}
        assert train_settings(cfg).optimiser == OptimiserSettings.from_config(recipe)
        assert spec(cfg, "hha")["optimiser"] == recipe  # in the cache key


def test_tripnet_pretraining_is_colour_only_and_names_its_own_steps():
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        hha = compose("pretrain", ["profile=smoke", "model=tripnet", "modality=hha"])
        zero = compose(
            "pretrain", ["profile=cpu", "model=tripnet", "profile.pretrain.tripnet.iterations=0"]
        )
        fcn = compose("pretrain", ["profile=cpu", "profile.pretrain.tripnet.iterations=0"])
    with pytest.raises(pretrain.PretrainError, match="model=tripnet takes modality=rgb"):
        pretrain.check(hha, "hha")
    with pytest.raises(
        pretrain.PretrainError, match=r"profile\.pretrain\.tripnet\.iterations must"
    ):
        pretrain.check(zero, "rgb")
    pretrain.check(fcn, "rgb")  # the FCNs' steps are their own
    assert pretrain.settings(fcn)["iterations"] == 3000
