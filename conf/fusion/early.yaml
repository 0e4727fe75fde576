# Early fusion: colour concatenated with depth (4 channels) or HHA (6) at the input.
defaults:
  - /schema_EarlyFusion@_here_
  - _self_
name: early
# Its chosen point, Table I's row: the optimiser's rate low (sweeps/grid_early.yaml: the lower validation loss over both modalities and 3 seeds).
lr_choice: low
# First-layer initialisation from the NYUDv2 nets (docs/facts.md §4): paper | code | caffe_mean.
init: paper
