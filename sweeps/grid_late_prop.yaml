# @package _global_
# Late proportional fusion's grid (docs/facts.md §5): 2 rates x 2 final-layer multipliers.
#   python -m trip_exp +sweep=grid_late_prop modality=d|hha
#   grid=default runs only the approach's default point (what the cpu profile's dvc repro does).
# Its fusion in the defaults: the sweep's values read the approach's own point from it.
defaults:
  - override /fusion: late_prop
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
