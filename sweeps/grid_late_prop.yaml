# @package _global_
# Late proportional fusion's grid (FACTS §5): 2 rates x 2 final-layer multipliers.
#   python -m trip_exp +sweep=grid_late_prop modality=d|hha
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      fusion: late_prop
      optimiser.lr_choice: high,low
      optimiser.final_lr_mult: 5,10
