# @package _global_
# The twin-pretrained d FCN-32s (python -m trip_exp.pretraining net=d is modality=d).
defaults:
  - override /modality: d
