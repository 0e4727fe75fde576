# @package _global_
# Seconds, for tests.
defaults:
  - override /optimiser: adam
profile:
  name: smoke
  width: 0.03125   # model.width: channel scale of the nets
  input_scale: 0.015625   # 1/64
  input: {height: 48, width: 80}
  twin: {height: 60, width: 96, frames: [5, 5, 5, 5]}
train:
  iterations: 6
  val_every: 3
