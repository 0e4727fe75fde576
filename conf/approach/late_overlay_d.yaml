# @package _global_
# Table I row: late overlay fusion, RGB-D.
defaults:
  - override /fusion: late_overlay
  - override /modality: d
