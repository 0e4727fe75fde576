# @package _global_
# The paper's grid for a single-modality net (FACTS §5): 2 rates x 2 final-layer multipliers.
#   python -m trip_exp +sweep=grid_none modality=rgb|d|hha
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      fusion: none
      optimiser.lr_choice: high,low
      optimiser.final_lr_mult: 5,10
