# @package _global_
# Table I row: late proportional fusion, RGB-D.
defaults:
  - override /fusion: late_prop
  - override /modality: d
