# @package _global_
# Table I row: early fusion, RGB-D.
defaults:
  - override /fusion: early
  - override /modality: d
# The early stage's default point (sweeps/grid_early.yaml): the grid's low rate.
optimiser:
  lr_choice: low
