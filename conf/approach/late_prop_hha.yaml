# @package _global_
# Table I row: late proportional fusion, RGB-HHA.
defaults:
  - override /fusion: late_prop
  - override /modality: hha
