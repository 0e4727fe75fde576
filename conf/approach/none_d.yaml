# @package _global_
# Table I row: no fusion, depth only.
defaults:
  - override /fusion: none
  - override /modality: d
