# @package _global_
# Table I row: late overlay fusion, RGB-HHA.
defaults:
  - override /fusion: late_overlay
  - override /modality: hha
# The nets of the none stage's default point (sweeps/grid_late_overlay.yaml): the low rate.
optimiser:
  lr_choice: low
