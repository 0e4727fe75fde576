# @package _global_
# Table I row: no fusion, colour only.
defaults:
  - override /fusion: none
  - override /modality: rgb
