# @package _global_
# Table I row: mid fusion, RGB-HHA.
defaults:
  - override /fusion: mid
  - override /modality: hha
