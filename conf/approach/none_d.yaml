# @package _global_
# Table I row: no fusion, depth only.
defaults:
  - override /fusion: none
  - override /modality: d
# The none stage's default point (sweeps/grid_none.yaml): the grid's low rate.
optimiser:
  lr_choice: low
