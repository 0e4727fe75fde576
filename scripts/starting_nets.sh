#!/usr/bin/env bash
# What the intervals hold fixed: the no-fusion rows of Table I (colour, depth, HHA alone, the
# committed 5 seeds) fine-tuned again from other starting nets, pretrained like the committed
# ones but at another pretraining seed (other rooms, other initialisation), and compared with
# the committed results by `trip_exp.tools.compare`. The committed nets are draw 0; this
# makes draws 1.. (docs/reproducibility.md, "Other starting nets").
#
#   bash scripts/starting_nets.sh            # draws 1 and 2, about 25 min on 2 cores
#   DRAWS=1 bash scripts/starting_nets.sh    # one draw
#
# Everything goes under $OUT (default ./starting_nets): the nets, an MLflow store, each draw's
# report (its per_seed.csv, tables, claims) and compare.md. Nothing in the project changes.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="$(realpath -m "${OUT:-starting_nets}")"
DRAWS="${DRAWS:-1,2}"
mkdir -p "$OUT"
export MLFLOW_TRACKING_URI="sqlite:///$OUT/mlflow.db"
LAUNCH="hydra/launcher=joblib hydra.launcher.n_jobs=2 train.threads=1"  # as params.yaml's launch

# The nets: one multirun, each draw's into its own folder (at the pinned level, on the CPU).
# shellcheck disable=SC2086
TRIP_EXP_KERNELS=avx2 python -m trip_exp.pretraining -m net=rgb,hha,d profile=cpu \
  "profile.pretrain.seed=$DRAWS" "out_dir=$OUT/nets/draw\${profile.pretrain.seed}" \
  tracking.experiment=starting-nets-pretrain train.device=cpu $LAUNCH

for draw in ${DRAWS//,/ }; do
  nets="$OUT/nets/draw$draw"
  # The `none` stage's command (dvc.yaml) with this draw's nets.
  # shellcheck disable=SC2086
  TRIP_EXP_KERNELS=avx2 python -m trip_exp +sweep=grid_none modality=rgb,d,hha seed=0,1,2,3,4 \
    profile=cpu grid=default data.root=data/twin data.hha_root=data/hha model.init=weights \
    "model.weights.rgb=$nets/rgb.pt" "model.weights.hha=$nets/hha.pt" "model.weights.d=$nets/d.pt" \
    "tracking.experiment=starting-nets-draw$draw" $LAUNCH
  python -m trip_exp.report --experiment "starting-nets-draw$draw" --out "$OUT/report-draw$draw"
  python -m trip_exp.tools.compare results "$OUT/report-draw$draw" | tee "$OUT/compare-draw$draw.md"
done
