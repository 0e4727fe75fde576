# @package _global_
# Table I row: late overlay fusion, RGB-HHA.
defaults:
  - override /fusion: late_overlay
  - override /modality: hha
