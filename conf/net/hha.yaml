# @package _global_
# The twin-pretrained hha FCN-32s (python -m trip_exp.pretraining net=hha is modality=hha).
defaults:
  - override /modality: hha
