# No fusion: one network on one modality (Table I rows "None").
defaults:
  - /schema_FusionBase@_here_
  - _self_
name: none
# Its chosen point, Table I's row: the optimiser's rate low (sweeps/grid_none.yaml: the paper's rule, the lower validation loss).
lr_choice: low
