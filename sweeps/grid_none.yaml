# @package _global_
# The paper's grid for a single-modality net (docs/facts.md §5): 2 rates x 2 final-layer multipliers.
#   python -m trip_exp +sweep=grid_none modality=rgb|d|hha
#   grid=default runs only the approach's default point (what the cpu profile's dvc repro does).
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      fusion: none
      optimiser.lr_choice: ${oc.select:grids.${grid}.lr_choice,${optimiser.lr_choice}}
      optimiser.final_lr_mult: ${oc.select:grids.${grid}.final_lr_mult,${optimiser.final_lr_mult}}
grids:
  # The default point takes the grid's low rate, as early fusion's: by the paper's rule (the
  # lower validation loss) over the three modalities and 3 seeds, low 0.1111 against high 0.1112,
  # a near tie; low for depth (3 of 3 seeds) and colour, high for HHA (docs/evidence.md). At
  # the high rate depth alone's seeds spread most of any row.
  default:
    lr_choice: low
  paper:
    lr_choice: "high,low"
    final_lr_mult: "5,10"
