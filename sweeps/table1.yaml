# @package _global_
# Table I: the 11 approaches, each over the 4 folds (test one floor, train on the others).
#   python -m trip_exp +sweep=table1 [profile=smoke] [hydra/launcher=joblib]
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      +approach: none_rgb,none_d,none_hha,early_d,early_hha,late_overlay_d,late_overlay_hha,mid_d,mid_hha,late_prop_d,late_prop_hha
