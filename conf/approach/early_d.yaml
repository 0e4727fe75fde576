# @package _global_
# Table I row: early fusion, RGB-D.
defaults:
  - override /fusion: early
  - override /modality: d
