# @package _global_
# Table II: TripNet, HHA and colour, trained on the 2nd, 4th and 7th floors and tested on the
# ground floor (no cross-validation).
#   python -m trip_exp +sweep=table2
defaults:
  - override /folds: ground_floor
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      +approach: tripnet,none_hha,none_rgb
