# @package _global_
# Early fusion's grid (docs/facts.md §5): 2 rates x first-layer multiplier {4, 10}, final fixed at 5.
#   python -m trip_exp +sweep=grid_early modality=d|hha
#   grid=default runs only the approach's default point (what the cpu profile's dvc repro does).
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      fusion: early
      optimiser.lr_choice: ${oc.select:grids.${grid}.lr_choice,${optimiser.lr_choice}}
      optimiser.first_lr_mult: ${oc.select:grids.${grid}.first_lr_mult,${optimiser.first_lr_mult}}
      optimiser.final_lr_mult: ${oc.select:grids.${grid}.final_lr_mult,${optimiser.final_lr_mult}}
grids:
  # The default point takes the grid's low rate. At the high one (Adam at 1e-3, conv1_1 at 4x),
  # early fusion's best snapshot stayed near its start on some floors and seeds, at the
  # everything-is-trip level; by the paper's rule (the lower validation loss), low wins over
  # both modalities and 3 seeds, 0.1115 against 0.1151 (docs/evidence.md).
  default:
    lr_choice: low
  paper:
    lr_choice: "high,low"
    first_lr_mult: "4,10"
    final_lr_mult: "5"
