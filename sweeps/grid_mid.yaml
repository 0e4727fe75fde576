# @package _global_
# Mid fusion's grid (docs/facts.md §5): 2 rates x final {5, 10} x shared-layer multiplier {2, 5}
# x shared-layer dropout {0.5, 0.75}: 16 jobs.
#   python -m trip_exp +sweep=grid_mid modality=d|hha
#   grid=default runs only the approach's default point (what the cpu profile's dvc repro does).
# Its fusion in the defaults: the sweep's values read the approach's own point from it.
defaults:
  - override /fusion: mid
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      optimiser.lr_choice: ${oc.select:grids.${grid}.lr_choice,${optimiser.lr_choice}}
      optimiser.final_lr_mult: ${oc.select:grids.${grid}.final_lr_mult,${optimiser.final_lr_mult}}
      optimiser.shared_lr_mult: ${oc.select:grids.${grid}.shared_lr_mult,${optimiser.shared_lr_mult}}
      fusion.shared_dropout: ${oc.select:grids.${grid}.shared_dropout,0.5}
grids:
  paper:
    lr_choice: "high,low"
    final_lr_mult: "5,10"
    shared_lr_mult: "2,5"
    shared_dropout: "0.5,0.75"
