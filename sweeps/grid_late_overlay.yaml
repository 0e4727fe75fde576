# @package _global_
# Late overlay's grid: the grid of the two single-modality nets it combines (each point reads,
# or first runs, fusion=none for colour and for the modality with the same hyperparameters).
#   python -m trip_exp +sweep=grid_late_overlay modality=d|hha
#   grid=default runs only the approach's default point (what the cpu profile's dvc repro does).
# Its fusion in the defaults: the sweep's values read the approach's own point from it.
defaults:
  - override /fusion: late_overlay
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      optimiser.lr_choice: ${oc.select:grids.${grid}.lr_choice,${optimiser.lr_choice}}
      optimiser.final_lr_mult: ${oc.select:grids.${grid}.final_lr_mult,${optimiser.final_lr_mult}}
grids:
  paper:
    lr_choice: "high,low"
    final_lr_mult: "5,10"
