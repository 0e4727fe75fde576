"""Pretraining: the CPU stand-in for the NYUDv2 FCN-32s nets every stream of the paper starts from.

The paper fine-tuned nets trained on NYUDv2's 40-class indoor segmentation: colour streams from
the colour net, depth and HHA streams from the HHA net (docs/facts.md §4). Those weights only
fit the paper profile's full-width VGG16, so for the cpu and smoke profiles this trains the
profile's own FCN-32s on a multi-class indoor segmentation task rendered by the twin's
renderer, on rooms Table I never sees (their own seeds, random looks and layouts), with room
surfaces and object kinds as classes. The lowest-validation-loss snapshot is written as a state
dict with Caffe layer names, which `model.weights.*` reads like a converted `.caffemodel`, with
a JSON record beside it. Every pretraining is an MLflow run (experiment
`trip_exp-pretrain-<profile>`).

    python -m trip_exp.pretrain modality=rgb|hha [profile=cpu] [out=PATH]

`model.init=twin` (the cpu and smoke profiles' default) makes or reuses these nets on demand,
cached under `data/cache/pretrained/` by every parameter they depend on.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from .config import PROJECT_ROOT, check_command_line, check_launcher, run_app
from .data import twin
from .data.dataset import Sample, network_input
from .data.hha import encode_variants, fill_depth, kinect2_matrix
from .data.layout import depth_from_units
from .errors import USER_EXIT, UserError
from .stopping import Killed, exit_killed, follow_parent, stop_on_signals

PRETRAIN_VERSION = 1  # bump when the rooms, the classes or the training change
MODALITIES = ("rgb", "hha", "d")
CLASSES = (
    "floor",
    "wall",
    "ceiling",
    "pillar",
    "pallet",
    "plank",
    "pipe",
    "paper_roll",
    "bucket",
    "cable",
    "hose",
    "ladder",
    "trestle",
)
_ROOM_SURFACE = {0: 0, 1: 2, 2: 1}  # scene material index (floor, ceiling, walls) -> class
_ROOM_STREAM = 7  # seeds [seed, 7, room, ...] are not used by the twin's four floors


class PretrainError(UserError, ValueError):
    """A pretraining setting that cannot work; names the key."""


# --- rooms ---------------------------------------------------------------------------------------


def random_style(rng: np.random.Generator) -> twin.FloorStyle:
    """A room of its own look: tones, light, size, clutter and object mix drawn at random."""

    def tone(lo, hi):
        g = rng.uniform(lo, hi)
        return tuple(float(c) for c in np.clip(g + rng.normal(0, 0.05, 3), 0.05, 0.95))

    return twin.FloorStyle(
        floor=tone(0.3, 0.6),
        wall=tone(0.45, 0.9),
        ceiling=tone(0.5, 0.85),
        light=tuple(float(c) for c in rng.uniform(0.8, 1.0, 3)),
        brightness=float(rng.uniform(0.75, 1.25)),
        ambient=float(rng.uniform(0.15, 0.32)),
        size=(float(rng.uniform(14, 24)), float(rng.uniform(12, 20))),
        pillar_spacing=float(rng.uniform(5.0, 8.0)),
        clutter=float(rng.uniform(0.15, 0.3)),
        weights={k: w * float(rng.uniform(0.5, 2.0)) for k, w in twin.floors._BASE_WEIGHTS.items()},
        floor_lines=bool(rng.random() < 0.4),
        wall_texture=int(rng.choice([twin.CONCRETE, twin.PLASTER])),
    )


def class_map(scene: twin.Scene, r: twin.Render) -> np.ndarray:
    """uint8 class of every pixel: room surfaces by material, objects by kind."""
    out = np.zeros(r.object_id.shape, np.uint8)
    room = r.object_id < 0
    for material, cls in _ROOM_SURFACE.items():
        out[room & (r.material == material)] = cls
    index = {k: i for i, k in enumerate(CLASSES)}
    for i in np.unique(r.object_id[~room]):
        out[r.object_id == i] = index[scene.objects[i].kind]
    return out


def render_rooms(
    seed: int, rooms: int, frames: int, height: int, width: int, first: int = 0, show=False
):
    """Frames of `rooms` random rooms: dicts with colour, depth (m), hha (as HHA_2), classes."""
    from .progress import bar

    K = kinect2_matrix(height, width)
    out = []
    for room in bar(range(first, first + rooms), desc="rendering rooms", unit="room", show=show):
        rng = np.random.default_rng([seed, _ROOM_STREAM, room])
        scene = twin.build_floor(random_style(rng), rng)
        for k in range(frames):
            frng = np.random.default_rng([seed, _ROOM_STREAM, room, 1, k])
            cam = twin.camera_for_frame(scene, frng, height, width)
            r = twin.render(scene, cam)
            colour = twin.shade(scene, cam, r, frng)
            # Depth as the twin writes and reads it: whole millimetres.
            units = np.round(twin.sense_depth(scene, r, frng) / twin.DEPTH_UNIT_M)
            depth = depth_from_units(units.astype(np.uint16), twin.DEPTH_UNIT_M)
            (hha,) = encode_variants(fill_depth(depth), K, depth, [twin.PAPER_FLOOR_LIMIT_M])
            out.append(
                {"colour": colour, "depth": depth, "hha": hha, "classes": class_map(scene, r)}
            )
    return out


def samples_of(frames: list[dict], modality: str, size, normalise: str) -> list[Sample]:
    """Training samples whose target is the class map at the input size."""
    import cv2

    image = {"rgb": "colour", "hha": "hha", "d": "depth"}[modality]
    samples = []
    for i, f in enumerate(frames):
        h, w = size
        target = cv2.resize(f["classes"], (w, h), interpolation=cv2.INTER_NEAREST)
        samples.append(
            Sample(
                key=("rooms", str(i)),
                stem=f"room_frame_{i}",
                inputs=[network_input(modality, f[image], size, normalise)],
                target=torch.from_numpy(target.astype(np.int64)),
                labels=f["classes"],
                objects=[],
                depth_valid=f["depth"] > 0,
            )
        )
    return samples


# --- what a pretrained net depends on --------------------------------------------------------


def spec(cfg: DictConfig, modality: str) -> dict:
    """Everything a pretrained net depends on, its code included; hashed into its cache name."""
    from .provenance import PRETRAIN_CODE, code_fingerprint

    p = cfg.profile
    return {
        "version": PRETRAIN_VERSION,
        "modality": modality,
        "pretrain": OmegaConf.to_container(p.pretrain, resolve=True),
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
        "code": code_fingerprint(PRETRAIN_CODE),
    }


def spec_hash(s: dict) -> str:
    return hashlib.sha256(json.dumps(s, sort_keys=True).encode()).hexdigest()[:12]


def cache_path(cfg: DictConfig, modality: str) -> Path:
    cache = Path(os.environ.get("TRIP_EXP_DATA", "data/cache"))
    cache = cache if cache.is_absolute() else PROJECT_ROOT / cache
    s = spec(cfg, modality)
    return cache / "pretrained" / f"{cfg.profile.name}-{modality}-{spec_hash(s)}.pt"


# --- training ------------------------------------------------------------------------------------


def _train_cfg(cfg: DictConfig) -> DictConfig:
    """The `train()` settings of a pretraining: Adam at the pretraining rate, no multipliers."""
    p = cfg.profile.pretrain
    return OmegaConf.create(
        {
            "train": {
                "iterations": int(p.iterations),
                "val_every": int(p.val_every),
                "device": cfg.train.device,
                "amp": bool(cfg.train.amp),
                "channels_last": bool(cfg.train.channels_last),
                "fast_path": bool(cfg.train.fast_path),
            },
            "optimiser": {
                "name": "adam",
                "lr": float(p.lr),
                "betas": [0.9, 0.999],
                "weight_decay": 5.0e-4,
                "bias_lr_mult": 2,
                "final_lr_mult": 1,
                "first_lr_mult": 1,
                "shared_lr_mult": 1,
                "loss": "mean",
            },
        }
    )


def mean_iou(model, samples: list[Sample], train_cfg: DictConfig) -> tuple[float, list[float]]:
    """Mean over the classes present of the IoU on the validation rooms (at the input size)."""
    from .train import forward, resolve_device

    n = len(CLASSES)
    confusion = np.zeros((n, n), np.int64)
    device = resolve_device(train_cfg.train.device)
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
    p = cfg.profile.get("pretrain")
    if p is None:
        raise PretrainError(f"profile={cfg.profile.name} has no `pretrain` settings")
    for key in ("iterations", "val_every"):
        if int(p[key]) < 1:
            raise PretrainError(f"profile.pretrain.{key} must be at least 1, not {p[key]}")


def pretrain(
    cfg: DictConfig, modality: str, out: Path, progress: bool = True, experiment: str | None = None
) -> dict:
    """Render the rooms, train, keep the best snapshot, write `out` (+ `.json`), log to MLflow.
    The caller's torch random state is left as it was: a net made on demand inside a fold
    must not change that fold's numbers."""
    with torch.random.fork_rng(devices=[]):
        return _pretrain(cfg, modality, out, progress, experiment)


def _pretrain(cfg, modality, out, progress, experiment) -> dict:
    from .models import FCN32s, set_fast_path
    from .provenance import file_digest, flat_params, git_state, library_versions
    from .store import tracking_uri
    from .tracking import Tracker, temp_dir
    from .train import train

    check(cfg, modality)
    p, s = cfg.profile.pretrain, spec(cfg, modality)
    seed = int(p.seed)
    h, w = int(cfg.profile.twin.height), int(cfg.profile.twin.width)
    size = (int(cfg.data.input.height), int(cfg.data.input.width))
    print(f"pretraining the {modality} net ({cfg.profile.name} profile)", flush=True)
    rooms = render_rooms(seed, int(p.rooms.train), int(p.rooms.frames), h, w, show=progress)
    val_rooms = render_rooms(
        seed, int(p.rooms.val), int(p.rooms.val_frames), h, w, int(p.rooms.train), progress
    )
    train_set = samples_of(rooms, modality, size, cfg.data.normalise)
    val_set = samples_of(val_rooms, modality, size, cfg.data.normalise)
    torch.manual_seed(seed)
    channels = 1 if modality == "d" else 3
    width, dropout = float(cfg.model.width), float(cfg.model.dropout)
    model = FCN32s(channels, width, dropout, source=modality, n_classes=len(CLASSES))
    set_fast_path(model, bool(cfg.train.fast_path))
    tcfg = _train_cfg(cfg)
    tracker = Tracker(tracking_uri(cfg), experiment or experiment_name(cfg))
    git = git_state()
    tags = {
        "level": "pretrain",
        "modality": modality,
        "profile": cfg.profile.name,
        "config_hash": spec_hash(s),
        "seed": str(seed),
        "mlflow.source.git.commit": git["commit"],
        "mlflow.source.git.dirty": git["dirty"],
        "mlflow.source.name": "python -m trip_exp.pretrain",
        "mlflow.source.type": "LOCAL",
        "mlflow.note.content": f"The twin-pretrained {modality} FCN-32s of the "
        f"{cfg.profile.name} profile: the CPU stand-in for the NYUDv2 nets the paper starts from.",
    } | {f"version.{k}": v for k, v in library_versions().items()}
    with tracker.run(f"pretrain-{modality}", tags) as run_id:
        tracker.client.log_dict(run_id, s, "spec.json")
        tracker.log_params(run_id, flat_params(OmegaConf.create(s)))
        if git["diff"]:
            tracker.client.log_text(run_id, git["diff"], "git.diff")
        result = train(
            model,
            train_set,
            val_set,
            tcfg,
            seed,
            desc=f"pretrain {modality}",
            progress=progress,
            on_validate=tracker.live_losses(run_id),
        )
        miou, per_class = mean_iou(model, val_set, tcfg)
        state = {
            k: v.detach().cpu().clone()
            for k, v in model.state_dict().items()
            if not k.startswith("upscore.")
        }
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
        tracker.log_metrics(
            run_id,
            {
                "val_miou": miou,
                "val_loss": result.best_val_loss,
                "train_seconds": result.seconds,
            },
        )
        tracker.client.set_tag(run_id, "best_iteration", str(result.best_iteration))
        tracker.log_metrics(run_id, {f"val_iou.{c}": v for c, v in record["val_iou"].items()})
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        with temp_dir() as tmp:  # written aside, moved into place: never a half file
            tmp_pt = Path(tmp) / out.name
            torch.save(state, tmp_pt)
            record["sha256"] = file_digest(tmp_pt)
            tmp_json = Path(tmp) / (out.stem + ".json")
            tmp_json.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
            tracker.log_file(run_id, tmp_json)
            os.replace(tmp_json, out.with_suffix(".json"))
            os.replace(tmp_pt, out)
    print(
        f"pretrained {modality}: val mIoU {100 * miou:.1f}% over {len(CLASSES)} classes, best "
        f"iteration {result.best_iteration}/{result.iterations}, {result.seconds:.0f} s -> {out}",
        flush=True,
    )
    return record


def needed(cfg: DictConfig) -> list[str]:
    """Which pretrained nets an approach starts from: rgb for colour streams, hha for HHA
    streams, `model.depth_from` (hha or d) for depth streams; early fusion's extra
    first-layer filters come from the second modality's net."""
    if cfg.model.name != "fcn32s_vgg16":
        return []
    m = cfg.modality.name
    second = cfg.model.get("depth_from", "hha") if m == "d" else m
    return [second] if cfg.fusion.name == "none" else ["rgb", second]


def ensure(cfg: DictConfig, progress: bool = True) -> dict[str, str]:
    """With `model.init=twin`: the paths of the approach's pretrained nets, made on first use
    (under a lock, so parallel jobs make each one once)."""
    from .locking import named_lock

    paths = {}
    for modality in needed(cfg):
        path = cache_path(cfg, modality)
        with named_lock(f"pretrain-{path.stem}"):
            if not path.is_file():  # its own experiment, whatever the approach logs to
                pretrain(cfg, modality, path, progress, f"trip_exp-pretrain-{cfg.profile.name}")
        paths[modality] = str(path)
    return paths


# --- command -------------------------------------------------------------------------------------


def _main() -> None:
    import hydra

    @hydra.main(version_base="1.3", config_path="../conf", config_name="pretrain")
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
                out = Path(cfg.out_dir) / f"{modality}.pt"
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
