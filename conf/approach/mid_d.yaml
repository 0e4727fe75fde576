# @package _global_
# Table I row: mid fusion, RGB-D.
defaults:
  - override /fusion: mid
  - override /modality: d
