"""The interval maths of the report (docs/evidence.md, "What the interval answers"): a t
interval over two variance components, training seeds and test frames, with Satterthwaite's
degrees of freedom; the minimum detectable difference of a design and its prediction for
another; the Monte Carlo error of the interval's ends; the resampling units (frames, or
blocks of consecutive frames); P(a run of A beats a run of B).

For a statistic with one value per seed (a cell: the seed's max-F1 point; a claim: the
difference of A's seed i and B's seed i): the estimate is the mean over the n seeds; the seed
component a = s^2 / n (s^2 the sample variance of the per-seed values, n - 1 df); the frame
component b = the bootstrap variance, over frame resamples stratified by fold, of the seed
mean with the seeds held fixed (df_f = resampling units - folds). SE = sqrt(a + b),
df = (a + b)^2 / (a^2 / (n - 1) + b^2 / df_f), interval = estimate +- t(df) SE. With one seed
a is not measured: frames only (b, df_f).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

LEVEL = 0.95
POWER = 0.80
BATCHES = 20  # the resamples split into this many batches for the ends' Monte Carlo error


def satterthwaite(a, df_a, b, df_b):
    """Degrees of freedom of a + b, two independent variance estimates with df_a and df_b
    (a component with df 0 is not measured and must be 0). inf when both are 0. Elementwise
    over arrays; a float for scalars."""
    a, df_a, b, df_b = (np.asarray(x, np.float64) for x in (a, df_a, b, df_b))
    with np.errstate(divide="ignore", invalid="ignore"):
        den = np.where(df_a > 0, a * a / df_a, 0.0) + np.where(df_b > 0, b * b / df_b, 0.0)
        df = np.where(den > 0, (a + b) ** 2 / den, math.inf)
    return float(df) if df.ndim == 0 else df


def t_quantile(p: float, df: float) -> float:
    return float(stats.t.ppf(p, df))


@dataclass(frozen=True)
class Estimate:
    """A mean over seeds with its two variance components (units of the values: percent)."""

    value: float
    seed_var: float  # a = s^2 / n; 0 with one seed (not measured)
    frame_var: float  # b, the frames' bootstrap variance of the seed mean, seeds fixed
    n_seeds: int
    n_units: int  # frame resampling units, all folds together
    n_folds: int
    mc_error: float = 0.0  # Monte Carlo sd of the 95 % interval's ends (`mc_error`)

    @property
    def frame_df(self) -> float:
        return float(max(self.n_units - self.n_folds, 1))

    @property
    def se(self) -> float:
        return math.sqrt(self.seed_var + self.frame_var)

    @property
    def df(self) -> float:
        return satterthwaite(self.seed_var, self.n_seeds - 1, self.frame_var, self.frame_df)

    def half(self, level: float = LEVEL) -> float:
        return t_quantile((1 + level) / 2, self.df) * self.se if self.se > 0 else 0.0

    def interval(self, level: float = LEVEL) -> tuple[float, float]:
        h = self.half(level)
        return self.value - h, self.value + h

    def mdd(self, level: float = LEVEL, power: float = POWER) -> float:
        """The smallest true difference a two-sided test at `level` detects with `power`:
        (t(1 - alpha/2, df) + t(power, df)) SE."""
        return (t_quantile((1 + level) / 2, self.df) + t_quantile(power, self.df)) * self.se

    def scaled(self, seeds: int, frame_factor: float = 1.0) -> Estimate:
        """The same variances for another design: `seeds` seeds (a scales by n / seeds) and
        `frame_factor` times the test frames (b by 1 / frame_factor, the units with it). With
        one seed measured a is unknown and stays 0."""
        a = self.seed_var * self.n_seeds / seeds if self.n_seeds > 1 else 0.0
        units = max(round(self.n_units * frame_factor), self.n_folds + 1)
        return replace(
            self,
            seed_var=a,
            frame_var=self.frame_var / frame_factor,
            n_seeds=seeds if self.n_seeds > 1 else 1,
            n_units=units,
            mc_error=0.0,
        )


def estimate(per_seed: np.ndarray, resampled: np.ndarray, n_units: int, n_folds: int) -> Estimate:
    """`per_seed`: the statistic at each seed (n,); `resampled`: the seed mean of it on each
    frame resample, seeds fixed (R,)."""
    per_seed = np.asarray(per_seed, np.float64)
    resampled = np.asarray(resampled, np.float64)
    n = len(per_seed)
    a = float(np.var(per_seed, ddof=1) / n) if n > 1 else 0.0
    b = float(np.var(resampled, ddof=1)) * unbias(n_units, n_folds) if len(resampled) > 1 else 0.0
    e = Estimate(float(np.mean(per_seed)), a, b, n, int(n_units), int(n_folds))
    return replace(e, mc_error=mc_error(e, resampled))


def another_draw_inside(seed_sd, n_seeds, frame_se, frame_df, grid: int = 200) -> np.ndarray:
    """The probability that another run of the same design (n new seeds, the same test
    frames) has its mean inside this run's 95 % interval, taking this run's seed sd as the
    truth; elementwise over arrays of cells. The other mean minus this one is
    N(0, 2 sigma^2 / n): the frames' error is the same in both, so only the seeds' differs.
    This run's interval is t(df) sqrt(s^2 / n + frame_se^2) with Satterthwaite's df, its
    own s^2 ~ sigma^2 chi2(n - 1) / (n - 1) averaged over on `grid` quantiles. With seeds
    alone it is P(|t(n-1)| < t(0.975, n-1) / sqrt 2), 0.88 at 5 seeds; as the frames
    dominate it tends to 1. With each cell's own s taken for sigma it overstates the share by
    up to 2.5 points (tests/test_compare.py's simulation)."""
    arrays = (np.asarray(x, np.float64) for x in (seed_sd, n_seeds, frame_se, frame_df))
    sigma, n, frame_se, frame_df = np.broadcast_arrays(*arrays)
    usable = (sigma > 0) & (n >= 2)
    n = np.where(usable, n, 2.0)[..., None]
    a = (np.where(usable, sigma, 1.0) ** 2)[..., None] / n
    b, df_b = (frame_se**2)[..., None], frame_df[..., None]
    q = (np.arange(grid) + 0.5) / grid
    seed_var = a * stats.chi2.ppf(q, n - 1) / (n - 1)  # this run's s^2 / n, on its quantiles
    df = satterthwaite(seed_var, n - 1, b, df_b)
    halves = stats.t.ppf((1 + LEVEL) / 2, df) * np.sqrt(seed_var + b)
    inside = np.mean(2 * stats.norm.cdf(halves / np.sqrt(2 * a)) - 1, axis=-1)
    return np.where(usable, inside, 1.0)


def unbias(n_units: int, n_folds: int) -> float:
    """The bootstrap variance of a mean of n units is (n - 1)/n of its unbiased estimate;
    stratified by fold, U/(U - folds) undoes that, pooled over the folds. It matters when the
    units are few (blocks of frames: the calibration's frame-dominated settings covered 88-92 %
    without it, 92-97 % with it; docs/evidence.md "Calibration")."""
    return n_units / (n_units - n_folds) if n_units > n_folds else 1.0


def mc_error(e: Estimate, resampled: np.ndarray, batches: int = BATCHES) -> float:
    """Monte Carlo sd of the 95 % interval's ends: the resamples split into `batches`, each
    batch's b gives its own half-width; their sd over sqrt(batches). (The estimate itself is
    exact: only b, and through it df, come from resampling.)"""
    size, f = len(resampled) // batches, unbias(e.n_units, e.n_folds)
    if size < 2:
        return math.nan
    halves = [
        replace(e, frame_var=float(np.var(resampled[k * size : (k + 1) * size], ddof=1)) * f).half()
        for k in range(batches)
    ]
    return float(np.std(halves, ddof=1) / math.sqrt(batches))


def units(frames: list[str], cluster: int = 1) -> np.ndarray:
    """Each frame's resampling unit in one fold, frames in their test order: blocks of
    `cluster` consecutive frames (1: every frame its own unit), a block never spanning two
    sequences (frames are named `<sequence>/<stem>`)."""
    if cluster < 1:
        raise ValueError(f"cluster must be at least 1 frame, not {cluster}")
    out, unit, run, previous = np.zeros(len(frames), np.int64), -1, 0, None
    for i, name in enumerate(frames):
        sequence = name.rpartition("/")[0]
        if sequence != previous or run == cluster:
            unit, run, previous = unit + 1, 0, sequence
        out[i], run = unit, run + 1
    return out


def pairs_better(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """P(a run of A beats a run of B) over every pair (A's seed i, B's seed j), ties half:
    `a`, `b` (..., n) give one value per leading index."""
    diff = np.asarray(a)[..., :, None] - np.asarray(b)[..., None, :]
    return np.mean((diff > 0) + 0.5 * (diff == 0), axis=(-2, -1))


def p_better_interval(
    a_res: np.ndarray, b_res: np.ndarray, rng: np.random.Generator, level: float = LEVEL
) -> tuple[float, float]:
    """Percentile interval of `pairs_better` (approximate): per resample r the seed indices
    drawn with replacement (the same for A and B: paired) and frames' resample r, jointly.
    `a_res`, `b_res`: (n, R) per-seed values on the frame resamples."""
    n, r = a_res.shape
    pick = rng.integers(n, size=(r, n))
    cols = np.arange(r)[:, None]
    values = pairs_better(a_res[pick, cols], b_res[pick, cols])
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(values, [tail, 100 - tail])
    return float(lo), float(hi)


def stream_of(key: str) -> int:
    """A random stream's number named by a key (a claim's id): stable across runs and
    independent of the other claims."""
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:4], "little")
