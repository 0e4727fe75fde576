# @package _global_
# Late overlay's grid: the grid of the two single-modality nets it combines (each point reads,
# or first runs, fusion=none for colour and for the modality with the same hyperparameters).
#   python -m trip_exp +sweep=grid_late_overlay modality=d|hha
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      fusion: late_overlay
      optimiser.lr_choice: high,low
      optimiser.final_lr_mult: 5,10
