# @package _global_
# Mid fusion's grid (FACTS §5): 2 rates x final {5, 10} x shared-layer multiplier {2, 5}
# x shared-layer dropout {0.5, 0.75}: 16 jobs.
#   python -m trip_exp +sweep=grid_mid modality=d|hha
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      fusion: mid
      optimiser.lr_choice: high,low
      optimiser.final_lr_mult: 5,10
      optimiser.shared_lr_mult: 2,5
      fusion.shared_dropout: 0.5,0.75
