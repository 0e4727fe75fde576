# @package _global_
# Table I row: early fusion, RGB-HHA.
defaults:
  - override /fusion: early
  - override /modality: hha
