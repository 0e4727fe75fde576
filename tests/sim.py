"""A frame simulator with known truth, for calibrating the evidence code (tests/test_calibration.py,
trip_exp/report/power.py's tests).

It writes what a fold run logs (`metrics.frame_stats`: per test frame a pixel histogram over the
1001-point threshold grid, [:, 0] other pixels and [:, 1] trip pixels, an object histogram and
an object count) for K approaches x n seeds x F test frames in 4 folds, straight as
histograms: no probability images, no `Scores.add` loop, so a replicate costs milliseconds.

The model. A frame has `pixels` pixels, of which 12 per object are trip (1 to 4 objects). A
pixel's latent score is N(0, 1) for other pixels and N(separation, 1) for trip pixels; its trip
probability is sigmoid(latent - 1). An object is detected up to the highest probability of its
pixels. The separation of approach k, seed s, frame j is

    mu_k + sigma_seed * z_ks + sigma_frame * e_j + sigma_own * e_kj

z_ks is the seed effect (training noise; one per approach and seed), e_j the frame's
difficulty (shared by every approach: the frames are the same), e_kj the approach's own
difficulty with the frame. The frame effects are standard normal and correlated within a
scene: consecutive blocks of `scene` frames of a fold share a component, so two frames of a
scene correlate by `rho`. The per-pixel draws add the binomial noise of finite frames.

The truth of a cell (the expected seed mean of the max-F1 point of the fold-averaged curves)
is the expected value of one seed's statistic, over seed effects and frame sets; `truth`
estimates it by simulating many independent (seed, frame set) draws of the same statistic, and
a claim's difference with common random numbers (the approaches on the same frames), so its
Monte Carlo error is small. It depends on the design (frames per fold), not on the seeds.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np

from trip_exp.report.evidence import Folds
from trip_exp.scoring.metrics import METRICS, THRESHOLDS, curves_of, threshold_index

BINS = len(THRESHOLDS)
OBJECT_PIXELS = 12  # trip pixels per object
MAX_OBJECTS = 4
SHIFT = 1.0  # probability = sigmoid(latent - SHIFT): most other pixels fall below 0.5


@dataclass(frozen=True)
class Setting:
    """One regime and design. Effects are on the latent scale (a separation of 1.5 gives an
    F1 near 40 %)."""

    name: str
    sigma_seed: float
    sigma_frame: float
    sigma_own: float
    rho: float = 0.6  # correlation of two frames of one scene
    scene: int = 4  # frames per scene (consecutive, within a fold)
    frames: tuple[int, ...] = (12, 12, 12, 12)  # test frames per fold
    pixels: int = 400

    def with_frames(self, factor: int) -> Setting:
        """The same regime on `factor` times the test frames (scenes as long as before)."""
        return replace(self, frames=tuple(factor * f for f in self.frames))


# Seed-dominated: the training noise moves a cell by more than the choice of frames does.
SEED_DOMINATED = Setting("seed-dominated", sigma_seed=0.15, sigma_frame=0.1, sigma_own=0.05)
# Frame-dominated: as the committed cpu results (a seed sd of about 1 F1 point against a
# frames-only half-width of about 4), frames and their scenes decide most of the uncertainty.
FRAME_DOMINATED = Setting("frame-dominated", sigma_seed=0.05, sigma_frame=0.7, sigma_own=0.35)
# Precise: four times the frames and little noise, so that a difference's SE (about 0.4
# point with 5 seeds) is small beside the equivalence margin, and TOST has power to test.
PRECISE = Setting(
    "precise", sigma_seed=0.02, sigma_frame=0.1, sigma_own=0.03, frames=(48, 48, 48, 48)
)


def scene_effects(setting: Setting, rng, lead: tuple[int, ...]) -> np.ndarray:
    """Standard normal frame effects (lead..., frames), correlated `rho` within each scene."""
    blocks = []
    for n in setting.frames:
        scenes = -(-n // setting.scene)
        common = rng.standard_normal((*lead, scenes)).repeat(setting.scene, axis=-1)[..., :n]
        blocks.append(common)
    common = np.concatenate(blocks, axis=-1)
    own = rng.standard_normal(common.shape)
    return np.sqrt(setting.rho) * common + np.sqrt(1 - setting.rho) * own


def draw_bins(setting: Setting, separation: np.ndarray, rng):
    """Grid indices of the trip slots (U x F x MAX_OBJECTS*OBJECT_PIXELS, object o's pixels
    at o*OBJECT_PIXELS...) and the other slots (U x F x pixels-OBJECT_PIXELS) of U score maps;
    a frame with n objects uses the first n*OBJECT_PIXELS trip slots and
    pixels - n*OBJECT_PIXELS other slots."""
    u, f = separation.shape
    trip = separation[..., None] + rng.standard_normal((u, f, MAX_OBJECTS * OBJECT_PIXELS))
    other = rng.standard_normal((u, f, setting.pixels - OBJECT_PIXELS))
    return _bins(trip), _bins(other)


def histograms(setting: Setting, separation: np.ndarray, n_objects: np.ndarray, rng, groups):
    """Pixel (U x G x BINS x 2) and object (U x G x BINS) histograms and object counts (U x
    G) of U score maps over F frames, frame j counted into group `groups[j]` (G groups: each
    frame its own, or the folds). `separation`: U x F; `n_objects`: U x F (or F)."""
    u, f = separation.shape
    n_obj = np.broadcast_to(n_objects, (u, f))
    n_groups = int(groups.max()) + 1
    bins_trip, bins_other = draw_bins(setting, separation, rng)
    trip_ok = np.arange(bins_trip.shape[-1]) < OBJECT_PIXELS * n_obj[..., None]
    # A frame with fewer objects has more other pixels: every frame has `pixels` in all.
    other_ok = np.arange(bins_other.shape[-1]) < (setting.pixels - OBJECT_PIXELS * n_obj)[..., None]
    cell = np.arange(u)[:, None] * n_groups + groups[None, :]  # U x F: the (unit, group) cell
    dump = u * n_groups * BINS * 2  # slots a frame does not have land here and are dropped
    keys = np.concatenate(
        [
            np.where(trip_ok, (cell[..., None] * BINS + bins_trip) * 2 + 1, dump).ravel(),
            np.where(other_ok, (cell[..., None] * BINS + bins_other) * 2, dump).ravel(),
        ]
    )
    pixels = np.bincount(keys, minlength=dump + 1)[:dump].reshape(u, n_groups, BINS, 2)
    best = bins_trip.reshape(u, f, MAX_OBJECTS, OBJECT_PIXELS).max(-1)  # detected up to here
    obj_ok = np.arange(MAX_OBJECTS) < n_obj[..., None]
    dump = u * n_groups * BINS
    okeys = np.where(obj_ok, cell[..., None] * BINS + best, dump).ravel()
    objects = np.bincount(okeys, minlength=dump + 1)[:dump].reshape(u, n_groups, BINS)
    counts = np.zeros((u, n_groups), np.int64)
    np.add.at(counts, (slice(None), groups), n_obj)
    return pixels, objects, counts


def _bins(latent: np.ndarray) -> np.ndarray:
    """Grid indices of the probabilities, as `Scores.add` computes them (float32 maps)."""
    prob = (1 / (1 + np.exp(SHIFT - latent))).astype(np.float32)
    return threshold_index(prob).astype(np.int64)


def draw_objects(setting: Setting, rng, lead: tuple[int, ...] = ()) -> np.ndarray:
    """Objects per frame, 1 to MAX_OBJECTS (a frame of the paper's data has a few)."""
    return 1 + rng.binomial(MAX_OBJECTS - 1, 0.4, size=(*lead, sum(setting.frames)))


def separations(setting, effects, n_seeds: int, rng, lead=()) -> np.ndarray:
    """K x lead x n_seeds x F separations: the approaches share the frame effects."""
    k, f = len(effects), sum(setting.frames)
    mu = np.asarray(effects, float).reshape(k, *([1] * (len(lead) + 2)))
    seed = setting.sigma_seed * rng.standard_normal((k, *lead, n_seeds, 1))
    shared = setting.sigma_frame * scene_effects(setting, rng, lead)[None, ..., None, :]
    own = setting.sigma_own * scene_effects(setting, rng, (k, *lead))[..., None, :]
    return np.broadcast_to(mu + seed + shared + own, (k, *lead, n_seeds, f))


def fold_of(setting: Setting) -> np.ndarray:
    return np.repeat(np.arange(len(setting.frames)), setting.frames)


def simulate(setting: Setting, effects: dict[str, float], n_seeds: int, rng) -> dict:
    """One replicate: approach name -> its n_seeds runs' Folds, on one set of test frames.
    Names with the same effect are distinct approaches of equal truth; for an A/A check
    pass one approach's list under two names."""
    names = list(effects)
    f = sum(setting.frames)
    sep = separations(setting, [effects[n] for n in names], n_seeds, rng)
    n_obj = draw_objects(setting, rng)
    pixels, objects, _ = histograms(setting, sep.reshape(-1, f), n_obj, rng, np.arange(f))
    pixels = pixels.reshape(len(names), n_seeds, f, BINS, 2).astype(np.int32)
    objects = objects.reshape(len(names), n_seeds, f, BINS).astype(np.int32)
    fold = fold_of(setting)
    frame_names = np.array([f"fold{fold[j]}/{j:04d}" for j in range(f)])
    out = {}
    for k, name in enumerate(names):
        out[name] = [
            Folds(
                {
                    f"fold{i}": {
                        "pixels": pixels[k, s, fold == i],
                        "objects": objects[k, s, fold == i],
                        "n_objects": n_obj[fold == i].astype(np.int32),
                        "frames": frame_names[fold == i],
                    }
                    for i in range(len(setting.frames))
                }
            )
            for s in range(n_seeds)
        ]
    return out


def cell_statistic(pixels: np.ndarray, objects: np.ndarray, counts: np.ndarray) -> dict:
    """The statistic `evidence.points` computes, batched: each metric in percent at the
    max-F1 threshold (first maximum) of the fold-averaged curves. pixels: N x folds x BINS x
    2, objects N x folds x BINS, counts N x folds."""
    mean = {m: 0.0 for m in METRICS}
    folds = pixels.shape[1]
    for i in range(folds):
        curves = curves_of(pixels[:, i], objects[:, i], counts[:, i])
        for m in METRICS:
            mean[m] = mean[m] + curves[m] / folds
    best = np.argmax(mean["f1"], axis=1)
    rows = np.arange(len(best))
    return {m: 100 * mean[m][rows, best] for m in METRICS}


def statistics(setting: Setting, effects, n_seeds: int, draws: int, rng) -> dict:
    """K x draws x n_seeds: each approach's seeds' statistics on `draws` independent frame
    sets, every approach and seed of a draw on the same frames (as in a real table)."""
    k, f = len(effects), sum(setting.frames)
    sep = separations(setting, effects, n_seeds, rng, (draws,))  # K x draws x seeds x F
    n_obj = np.broadcast_to(draw_objects(setting, rng, (draws,))[:, None], (k, draws, n_seeds, f))
    pixels, objects, counts = histograms(
        setting, sep.reshape(-1, f), n_obj.reshape(-1, f), rng, fold_of(setting)
    )
    stat = cell_statistic(pixels, objects, counts)
    return {m: v.reshape(k, draws, n_seeds) for m, v in stat.items()}


@functools.cache
def _one_seed_values(setting: Setting, effect: float, metric: str, draws: int) -> np.ndarray:
    """One approach's statistic on `draws` independent (seed, frame set) draws. Every effect
    gets the very same random draws (common random numbers): its marginal distribution is
    as it should be, and the differences between effects carry almost no Monte Carlo noise."""
    chunk = 200  # draws at once: keeps the histograms near 100 MB
    out = []
    for c in range(-(-draws // chunk)):
        rng = np.random.default_rng([draws, c])
        out.append(statistics(setting, (effect,), 1, chunk, rng)[metric][0, :, 0])
    return np.concatenate(out)[:draws]


def truth(setting: Setting, effects: tuple[float, ...], metric: str = "f1", draws: int = 4000):
    """(mean, Monte Carlo se) of each approach's statistic and of its difference first - it,
    percent: the estimands (cached per setting and effect for the session)."""
    values = np.stack([_one_seed_values(setting, float(e), metric, draws) for e in effects])
    diff = values[:1] - values
    n = values.shape[1]
    return (
        values.mean(1),
        values.std(1, ddof=1) / np.sqrt(n),
        diff.mean(1),
        diff.std(1, ddof=1) / np.sqrt(n),
    )


def effect_for_difference(setting: Setting, base: float, target: float, metric: str = "f1"):
    """The effect mu whose truth lies `target` points above `base`'s: secant steps on the
    truth (smooth and increasing in mu, and free of noise between effects)."""
    lo, hi = base, base + (0.1 if target > 0 else -0.1)
    d_lo = 0.0
    for _ in range(8):
        d_hi = -truth(setting, (base, hi), metric)[2][1]
        if abs(d_hi - target) < 0.01 or d_hi == d_lo:
            break
        lo, hi, d_lo = hi, hi + (target - d_hi) * (hi - lo) / (d_hi - d_lo), d_hi
    return float(hi)
