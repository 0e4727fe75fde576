# @package _global_
# TripNet's twin-pretrained AlexNet (python -m trip_exp.pretraining net=tripnet is
# model=tripnet modality=rgb), so that one multirun can pretrain every net:
# `-m net=tripnet,rgb,hha,d` (dvc.yaml's pretrain stage).
defaults:
  - override /model: tripnet
  - override /modality: rgb
