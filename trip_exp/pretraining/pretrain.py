"""Pretraining: the CPU stand-in for the NYUDv2 FCN-32s nets every stream of the paper starts from.

The paper fine-tuned nets trained on NYUDv2's 40-class indoor segmentation: colour streams from
the colour net, depth and HHA streams from the HHA net (docs/facts.md §4). Those weights only
fit the paper profile's full-width VGG16, so for the cpu and smoke profiles this trains the
profile's own FCN-32s on a multi-class indoor segmentation task rendered by the twin's
renderer, on rooms Table I never sees (their own seeds, random looks and layouts), with room
surfaces and object kinds as classes. The lowest-validation-loss snapshot is written as a state
dict with Caffe layer names, which `model.weights.*` reads like a converted `.caffemodel`, with
a JSON record beside it. TripNet's AlexNet (Table II) is pretrained the same way, as the
stand-in for the ImageNet net its prototype started from. Every pretraining is an MLflow run
(experiment `trip_exp-pretrain-<profile>`).

    python -m trip_exp.pretraining modality=rgb|hha [profile=cpu] [out=PATH]
    python -m trip_exp.pretraining model=tripnet     # TripNet's AlexNet, on the same rooms

`model.init=twin` (the cpu and smoke profiles' default) makes or reuses these nets on demand,
cached under `data/cache/pretrained/` by every parameter they depend on.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path
from typing import get_type_hints

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from trip_exp.app.stopping import Killed, exit_killed, follow_parent, stop_on_signals
from trip_exp.config import CONF_DIR, PROJECT_ROOT, check_command_line, check_launcher, run_app
from trip_exp.config.schema import PretrainSettings, Steps
from trip_exp.data.dataset import Sample
from trip_exp.errors import USER_EXIT, UserError
from trip_exp.training.loop import OptimiserSettings, TrainSettings, forward, resolve_device, train

from .rooms import CLASSES, render_rooms, samples_of

PRETRAIN_VERSION = 1  # bump when the rooms, the classes or the training change
MODALITIES = ("rgb", "hha", "d")


class PretrainError(UserError, ValueError):
    """A pretraining setting that cannot work; names the key."""


# The nets every fusion starts from: the default, pretrained without the registry, so the
# FCNs' pretrain stage depends on no approach's code.
FCN = "fcn32s_vgg16"
FCN_NOTE = (
    "The twin-pretrained {modality} FCN-32s of the {profile} profile: the CPU stand-in for the "
    "NYUDv2 nets the paper starts from."
)
# The sub-blocks of `profile.pretrain` that are a net's own steps (`PretrainedNet.steps`).
OWN_STEPS = tuple(k for k, t in get_type_hints(PretrainSettings).items() if t is Steps)


def own_net(cfg: DictConfig):
    """The registry entry of a model pretrained its own way (`Approach.pretrained`); None for
    the FCN-32s."""
    name = cfg.model.name
    if name == FCN:
        return None
    from trip_exp import approaches

    entry = approaches.get(name) if name in approaches.names() else None
    if entry is None or entry.pretrained is None:
        made = [FCN] + [a.name for a in approaches.every() if a.pretrained is not None]
        raise PretrainError(f"model={name}: pretraining makes {' and '.join(made)}")
    return entry


def settings(cfg: DictConfig) -> dict:
    """The profile's `pretrain` block as the configured net trains: a net of its own at its
    own steps where the profile gives them (`PretrainedNet.steps`)."""
    block = OmegaConf.to_container(cfg.profile.pretrain, resolve=True)
    own = {k: block.pop(k, None) or {} for k in OWN_STEPS}
    entry = own_net(cfg)
    if entry is None:
        return block
    return block | {k: v for k, v in own[entry.pretrained.steps].items() if v is not None}


def spec(cfg: DictConfig, modality: str) -> dict:
    """Everything a pretrained net depends on, its code included; hashed into its cache name."""
    from trip_exp.result_code import PRETRAIN, pretrain_code
    from trip_exp.tracking.provenance import code_fingerprint, runtime

    p, entry = cfg.profile, own_net(cfg)
    # An FCN's spec has no model key: its nets keep the names and records they had before
    # TripNet was pretrained too.
    net = entry.pretrained.model_keys if entry else ()
    return ({"model": {k: cfg.model[k] for k in net}} if net else {}) | {
        "version": PRETRAIN_VERSION,
        "modality": modality,
        "pretrain": settings(cfg),
        "optimiser": optimiser_recipe(float(p.pretrain.lr)),
        "render": [int(p.twin.height), int(p.twin.width)],
        "input": [int(cfg.data.input.height), int(cfg.data.input.width)],
        "normalise": str(cfg.data.normalise),
        "width": float(cfg.model.width),
        "dropout": float(cfg.model.dropout),
        "classes": list(CLASSES),
        # how it is computed: the same net, other float rounding, so other bits
        "channels_last": bool(cfg.train.channels_last),
        "fast_path": bool(cfg.train.fast_path),
        "amp": bool(cfg.train.amp),
        "code": code_fingerprint(pretrain_code(entry.name) if entry else PRETRAIN),
        "runtime": runtime(cfg),  # threads, kernel level, lock: each changes the bits
    }


def spec_hash(s: dict) -> str:
    return hashlib.sha256(json.dumps(s, sort_keys=True).encode()).hexdigest()[:12]


def cache_path(cfg: DictConfig, modality: str) -> Path:
    cache = Path(os.environ.get("TRIP_EXP_DATA", "data/cache"))
    cache = cache if cache.is_absolute() else PROJECT_ROOT / cache
    name = f"{cfg.profile.name}-{net_name(cfg, modality)}-{spec_hash(spec(cfg, modality))}.pt"
    return cache / "pretrained" / name


def net_name(cfg: DictConfig, modality: str) -> str:
    """`<modality>` for an FCN-32s, `<prefix>-<modality>` for a net of its own (tripnet-rgb)."""
    return f"{entry.pretrained.prefix}-{modality}" if (entry := own_net(cfg)) else modality


# --- training ------------------------------------------------------------------------------------


# A net pretrained from noise learns with Adam (Caffe's tiny SGD rates assume a pretrained
# start), whatever optimiser the profile fine-tunes with and whatever a job overrides.
OPTIMISER = CONF_DIR / "optimiser" / "adam.yaml"


def optimiser_recipe(lr: float) -> dict:
    """conf/optimiser/adam.yaml at the pretraining rate, with no per-layer multipliers: a
    pretrained net has no new layers."""
    node = OmegaConf.load(OPTIMISER)
    node.pop("defaults", None)  # its schema: Hydra's business
    recipe = OmegaConf.to_container(node, resolve=True)
    for key in ("lrs", "lr_choice"):  # the fine-tuning grid's rates, not this one
        recipe.pop(key)
    return recipe | {"lr": lr, "final_lr_mult": 1, "first_lr_mult": 1, "shared_lr_mult": 1}


def train_settings(cfg: DictConfig) -> TrainSettings:
    """What a pretraining trains by: its own steps and optimiser, the job's device and
    computation (`train.*`, which change the bits, so they are in its spec)."""
    p = settings(cfg)
    return TrainSettings(
        iterations=int(p["iterations"]),
        val_every=int(p["val_every"]),
        optimiser=OptimiserSettings.from_config(optimiser_recipe(float(p["lr"]))),
        device=str(cfg.train.device),
        amp=bool(cfg.train.amp),
        channels_last=bool(cfg.train.channels_last),
        fast_path=bool(cfg.train.fast_path),
    )


def mean_iou(model, samples: list[Sample], settings: TrainSettings) -> tuple[float, list[float]]:
    """Mean over the classes present of the IoU on the validation rooms (at the input size)."""
    n = len(CLASSES)
    confusion = np.zeros((n, n), np.int64)
    device = resolve_device(settings.device)
    model.to(device).eval()
    with torch.no_grad():
        for s in samples:
            pred = forward(model, s, device).argmax(1)[0].cpu().numpy().ravel()
            truth = s.target.numpy().ravel()
            confusion += np.bincount(truth * n + pred, minlength=n * n).reshape(n, n)
    tp = np.diag(confusion).astype(float)
    union = confusion.sum(0) + confusion.sum(1) - tp
    present = confusion.sum(1) > 0
    iou = np.where(union > 0, tp / np.maximum(union, 1), 0.0)
    return float(iou[present].mean()), iou.tolist()


def experiment_name(cfg: DictConfig) -> str:
    return str(cfg.tracking.experiment)  # conf/pretrain.yaml: trip_exp-pretrain-<profile>


def check(cfg: DictConfig, modality: str) -> None:
    if modality not in MODALITIES:
        raise PretrainError(f"modality={modality}: pretraining makes {', '.join(MODALITIES)} nets")
    if cfg.profile.get("pretrain") is None:
        raise PretrainError(f"profile={cfg.profile.name} has no `pretrain` settings")
    net = entry.pretrained if (entry := own_net(cfg)) else None
    if net is not None and modality not in net.modalities:
        raise PretrainError(
            f"model={cfg.model.name} takes modality={'|'.join(net.modalities)}, not {modality}"
        )
    p = settings(cfg)
    own = (cfg.profile.pretrain.get(net.steps) or {}) if net else {}
    for key in ("iterations", "val_every"):
        where = f"{net.steps}." if own.get(key) is not None else ""
        if int(p[key]) < 1:
            raise PretrainError(f"profile.pretrain.{where}{key} must be at least 1, not {p[key]}")


def pretrain(
    cfg: DictConfig, modality: str, out: Path, progress: bool = True, experiment: str | None = None
) -> dict:
    """Render the rooms, train, keep the best snapshot, write `out` (+ `.json`), log to MLflow.
    The caller's torch random state is left as it was: a net made on demand inside a fold
    must not change that fold's numbers."""
    with torch.random.fork_rng(devices=[]):
        return _pretrain(cfg, modality, out, progress, experiment)


def _frames(cfg, modality: str, progress: bool) -> tuple[list[Sample], list[Sample]]:
    """The pretraining's training and validation rooms, rendered and made into samples."""
    p = cfg.profile.pretrain
    seed = int(p.seed)
    h, w = int(cfg.profile.twin.height), int(cfg.profile.twin.width)
    size = (int(cfg.data.input.height), int(cfg.data.input.width))
    rooms = render_rooms(seed, int(p.rooms.train), int(p.rooms.frames), h, w, show=progress)
    val_rooms = render_rooms(
        seed, int(p.rooms.val), int(p.rooms.val_frames), h, w, int(p.rooms.train), progress
    )
    train_set = samples_of(rooms, modality, size, cfg.data.normalise)
    return train_set, samples_of(val_rooms, modality, size, cfg.data.normalise)


def _tags(cfg, modality: str, s: dict, git: dict) -> dict[str, str]:
    from trip_exp.tracking.provenance import library_versions

    note = entry.pretrained.note if (entry := own_net(cfg)) else FCN_NOTE
    return {
        "level": "pretrain",
        "model": cfg.model.name,
        "metric_unit": "percent",  # its IoUs, like every run's metrics (scoring.metrics.UNIT_TAG)
        "modality": modality,
        "profile": cfg.profile.name,
        "config_hash": spec_hash(s),
        "seed": str(int(cfg.profile.pretrain.seed)),
        "mlflow.source.git.commit": git["commit"],
        "mlflow.source.git.dirty": git["dirty"],
        "mlflow.source.name": "python -m trip_exp.pretraining",
        "mlflow.source.type": "LOCAL",
        "mlflow.note.content": note.format(modality=modality, profile=cfg.profile.name),
    } | {f"version.{k}": v for k, v in library_versions().items()}


def _pretrain(cfg, modality, out, progress, experiment) -> dict:
    from trip_exp.tracking.provenance import flat_params, git_state
    from trip_exp.tracking.runs import Tracker
    from trip_exp.tracking.store import tracking_uri

    check(cfg, modality)
    s, seed = spec(cfg, modality), int(cfg.profile.pretrain.seed)
    name = f"pretrain-{net_name(cfg, modality)}"  # pretrain-tripnet-rgb
    print(f"{name} ({cfg.profile.name} profile)", flush=True)
    train_set, val_set = _frames(cfg, modality, progress)
    torch.manual_seed(seed)
    model = _net(cfg, modality)
    how = train_settings(cfg)
    tracker = Tracker(tracking_uri(cfg), experiment or experiment_name(cfg))
    git = git_state()
    with tracker.run(name, _tags(cfg, modality, s, git)) as run_id:
        tracker.client.log_dict(run_id, s, "spec.json")
        tracker.log_params(run_id, flat_params(OmegaConf.create(s)))
        if git["diff"]:
            tracker.client.log_text(run_id, git["diff"], "git.diff")
        live = tracker.live_losses(run_id)
        desc = name.replace("-", " ", 1)  # pretrain tripnet-rgb
        result = train(model, train_set, val_set, how, seed, desc, progress, on_validate=live)
        miou, per_class = mean_iou(model, val_set, how)
        record = {
            "modality": modality,
            "classes": list(CLASSES),
            "val_miou": miou,
            "val_iou": dict(zip(CLASSES, per_class, strict=True)),
            "best_iteration": result.best_iteration,
            "best_val_loss": result.best_val_loss,
            "train_frames": len(train_set),
            "val_frames": len(val_set),
            "seconds": round(result.seconds, 1),
            "spec": s,
            "mlflow_run": run_id,
        }
        metrics = {"val_miou": 100 * miou, "val_loss": result.best_val_loss}
        tracker.log_metrics(run_id, metrics | {"train_seconds": result.seconds})
        tracker.client.set_tag(run_id, "best_iteration", str(result.best_iteration))
        iou = {f"val_iou.{c}": 100 * v for c, v in record["val_iou"].items()}
        tracker.log_metrics(run_id, iou)
        _save(tracker, run_id, model, record, Path(out))
    print(
        f"{name.removeprefix('pretrain-')} pretrained: val mIoU {100 * miou:.1f}% over "
        f"{len(CLASSES)} classes, best "
        f"iteration {result.best_iteration}/{result.iterations}, {result.seconds:.0f} s -> {out}",
        flush=True,
    )
    return record


def _net(cfg, modality: str):
    """The net to pretrain, with one score per room class."""
    from trip_exp.models import FCN32s, set_fast_path

    if (entry := own_net(cfg)) is not None:
        return entry.pretrained.build(cfg, n_classes=len(CLASSES))
    channels = 1 if modality == "d" else 3
    width, dropout = float(cfg.model.width), float(cfg.model.dropout)
    model = FCN32s(channels, width, dropout, source=modality, n_classes=len(CLASSES))
    set_fast_path(model, bool(cfg.train.fast_path))
    return model


def _save(tracker, run_id: str, model, record: dict, out: Path) -> None:
    """The net's weights (no frozen upsampling) and its JSON record beside them, written aside
    and moved into place: never a half file."""
    from trip_exp.tracking.provenance import file_digest
    from trip_exp.tracking.runs import temp_dir

    state = {
        k: v.detach().cpu().clone()
        for k, v in model.state_dict().items()
        if not k.startswith("upscore.")
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    with temp_dir() as tmp:
        tmp_pt = Path(tmp) / out.name
        torch.save(state, tmp_pt)
        record["sha256"] = file_digest(tmp_pt)
        tmp_json = Path(tmp) / (out.stem + ".json")
        tmp_json.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
        tracker.log_file(run_id, tmp_json)
        os.replace(tmp_json, out.with_suffix(".json"))
        os.replace(tmp_pt, out)


def ensure(cfg: DictConfig, nets: dict[str, str], progress: bool = True) -> dict[str, str]:
    """With `model.init=twin`: the paths of the pretrained nets `nets` names (`model.weights`
    key: modality, `approaches.start_nets`), made on first use (under a lock, so parallel
    jobs make each one once)."""
    from trip_exp.locking import named_lock

    paths = {}
    for key, modality in nets.items():
        path = cache_path(cfg, modality)
        with named_lock(f"pretrain-{path.stem}"):
            if not path.is_file():  # its own experiment, whatever the approach logs to
                pretrain(cfg, modality, path, progress, f"trip_exp-pretrain-{cfg.profile.name}")
        paths[key] = str(path)
    return paths


# --- command -------------------------------------------------------------------------------------


def _main() -> None:
    import hydra

    @hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="pretrain")
    def main(cfg: DictConfig) -> None:
        stop_on_signals()
        follow_parent()
        if cfg.train.threads:
            torch.set_num_threads(int(cfg.train.threads))
        modality = cfg.modality.name
        try:
            check(cfg, modality)
            if cfg.out:
                out = Path(cfg.out)
            elif cfg.out_dir:
                out = Path(cfg.out_dir) / f"{net_name(cfg, modality)}.pt"
            else:
                out = cache_path(cfg, modality)
            if not (cfg.out or cfg.out_dir) and out.is_file():
                print(f"pretrained {modality} net up to date: {out}")
                return
            pretrain(cfg, modality, out)
        except UserError as err:
            print(f"error: {err}", file=sys.stderr)
            sys.exit(USER_EXIT)
        except Killed as err:  # its run ended KILLED, no weights written
            exit_killed(err)

    try:
        check_launcher(sys.argv[1:])
        check_command_line(sys.argv[1:], "pretrain")
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(USER_EXIT)
    try:
        run_app(main)
    except Killed as err:  # in the sweep process: its workers are stopped
        print(f"stopped by {err}: the runs it had open ended KILLED", file=sys.stderr)
        exit_killed(err)


if __name__ == "__main__":
    _main()
