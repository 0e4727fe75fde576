# @package _global_
# The twin-pretrained rgb FCN-32s (python -m trip_exp.pretraining net=rgb is modality=rgb).
defaults:
  - override /modality: rgb
