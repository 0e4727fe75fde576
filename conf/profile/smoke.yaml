# @package _global_
# Seconds, for tests.
defaults:
  - override /optimiser: adam
profile:
  name: smoke
  twin: {height: 60, width: 96, frames: [5, 5, 5, 5]}
  pretrain:
    seed: 0
    rooms: {train: 2, frames: 4, val: 1, val_frames: 2}
    iterations: 6
    val_every: 3
    lr: 1.0e-3
model:
  width: 0.03125   # channel scale of the nets (1 = the paper's)
  init: twin
  depth_from: d
data:
  input: {height: 48, width: 80}   # the size frames reach the nets at
  normalise: unit   # every modality at std ~1, as the twin-pretrained nets saw it
tracking:
  system_metrics: false   # sample CPU, memory and GPU use of each approach run
train:
  iterations: 6
  val_every: 3
