#!/usr/bin/env bash
# What the intervals hold fixed: the no-fusion rows of Table I (colour, depth, HHA alone, the
# committed 5 seeds) fine-tuned again from other starting nets, pretrained like the committed
# ones but at another pretraining seed (other rooms, other initialisation), and compared with
# the committed results by `trip_exp.tools.compare`. The committed nets are draw 0; this
# makes draws 1.. (docs/evidence.md, "Other starting nets").
#
#   bash scripts/starting_nets.sh            # draws 1 and 2, about 32 min on 2 cores
#   DRAWS=1 bash scripts/starting_nets.sh    # one draw
#
# Everything goes under $OUT (default .cache/starting_nets, git-ignored): the nets, an MLflow
# store, each draw's report (its per_seed.csv, tables, claims) and compare-draw<k>.md.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="$(realpath -m "${OUT:-.cache/starting_nets}")"
DRAWS="${DRAWS:-1,2}"
mkdir -p "$OUT"
export MLFLOW_TRACKING_URI="sqlite:///$OUT/mlflow.db"
LAUNCH="hydra/launcher=joblib hydra.launcher.n_jobs=2 train.threads=1"  # as params.yaml's launch

# The nets: one multirun, each draw's into its own folder (at the pinned level, on the CPU).
# shellcheck disable=SC2086
TRIP_EXP_KERNELS=avx2 python -m trip_exp.pretraining -m net=rgb,hha,d profile=cpu \
  "profile.pretrain.seed=$DRAWS" "out_dir=$OUT/nets/draw\${profile.pretrain.seed}" \
  tracking.experiment=starting-nets-pretrain train.device=cpu "hydra.sweep.dir=$OUT/multirun/pretrain" \
  $LAUNCH

for draw in ${DRAWS//,/ }; do
  nets="$OUT/nets/draw$draw"
  # The `none` stage's command (dvc.yaml) with this draw's nets.
  # shellcheck disable=SC2086
  TRIP_EXP_KERNELS=avx2 python -m trip_exp +sweep=grid_none modality=rgb,d,hha seed=0,1,2,3,4 \
    profile=cpu grid=default data.root=data/twin data.hha_root=data/hha model.init=weights \
    "model.weights.rgb=$nets/rgb.pt" "model.weights.hha=$nets/hha.pt" "model.weights.d=$nets/d.pt" \
    "tracking.experiment=starting-nets-draw$draw" "hydra.sweep.dir=$OUT/multirun/draw$draw" $LAUNCH
  python -m trip_exp.report --experiment "starting-nets-draw$draw" --out "$OUT/report-draw$draw"
  python -m trip_exp.tools.compare results "$OUT/report-draw$draw" | tee "$OUT/compare-draw$draw.md"
done

# Each cell's mean at every draw (draw 0: the committed results), the seeds' sd within a draw
# and the sd between draws' means beyond what the seeds explain (one-way random effects:
# var(draw means) - mean(seed variance) / n, floored at 0).
python - "$OUT" "$DRAWS" <<'PY'
import csv, sys
from pathlib import Path
import numpy as np
from trip_exp.tools.compare import per_seed_values
out, draws = Path(sys.argv[1]), sys.argv[2].split(",")
folders = [Path("results")] + [out / f"report-draw{d}" for d in draws]
tables = [per_seed_values(f) for f in folders]
print("\n| cell | " + " | ".join(f"draw {i}" for i in ["0", *draws]) + " | seed sd | sd between draws |")
print("|---|" + "---:|" * (len(folders) + 2))
for key in sorted(k for k in tables[1] if k[2] in ("f1", "trip_iou") and k[0] == "I"):
    seeds = [t[key] for t in tables if key in t]
    means, n = np.array([np.mean(s) for s in seeds]), len(seeds[0])
    within = np.mean([np.var(s, ddof=1) for s in seeds])
    between = max(np.var(means, ddof=1) - within / n, 0.0) ** 0.5
    print(f"| {key[1]} {key[2]} | " + " | ".join(f"{m:.1f}" for m in means)
          + f" | {within ** 0.5:.1f} | {between:.1f} |")
claims = [{r["id"]: r for r in csv.DictReader((f / "claims.csv").open())} for f in folders]
print("\n| claim | " + " | ".join(f"draw {i}" for i in ["0", *draws]) + " |")
print("|---|" + "---|" * len(folders))
for cid in claims[0]:
    if all(c[cid]["ours"] for c in claims):
        cells = [f"{float(c[cid]['ours']):+.2f} [{float(c[cid]['ci_low']):+.2f}, "
                 f"{float(c[cid]['ci_high']):+.2f}] {c[cid]['verdict']}" for c in claims]
        print(f"| {cid} | " + " | ".join(cells) + " |")
PY
