# @package _global_
# Early fusion's grid (docs/facts.md §5): 2 rates x first-layer multiplier {4, 10}, final fixed at 5.
#   python -m trip_exp +sweep=grid_early modality=d|hha
#   grid=default runs only the approach's default point (what the cpu profile's dvc repro does).
# Its fusion in the defaults: the sweep's values read the approach's own point from it.
defaults:
  - override /fusion: early
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      optimiser.lr_choice: ${oc.select:grids.${grid}.lr_choice,${optimiser.lr_choice}}
      optimiser.first_lr_mult: ${oc.select:grids.${grid}.first_lr_mult,${optimiser.first_lr_mult}}
      optimiser.final_lr_mult: ${oc.select:grids.${grid}.final_lr_mult,${optimiser.final_lr_mult}}
grids:
  paper:
    lr_choice: "high,low"
    first_lr_mult: "4,10"
    final_lr_mult: "5"
