# @package _global_
# Early fusion's grid (FACTS §5): 2 rates x first-layer multiplier {4, 10}, final fixed at 5.
#   python -m trip_exp +sweep=grid_early modality=d|hha
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      fusion: early
      optimiser.lr_choice: high,low
      optimiser.first_lr_mult: 4,10
      optimiser.final_lr_mult: 5
