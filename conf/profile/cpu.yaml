# @package _global_
# Small enough for all of Table I with the paper's grid on a 2-core laptop CPU.
defaults:
  - override /optimiser: adam
profile:
  name: cpu
  width: 0.0625   # model.width: channel scale of the nets
  input_scale: 0.015625   # 1/64: unit-ish inputs for nets trained from noise
  input: {height: 135, width: 240}
  twin: {height: 270, width: 480, frames: [30, 32, 40, 16]}
train:
  iterations: 150
  val_every: 25
