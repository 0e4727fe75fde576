# @package _global_
# Table I row: no fusion, HHA only.
defaults:
  - override /fusion: none
  - override /modality: hha
