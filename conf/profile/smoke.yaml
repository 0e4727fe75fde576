# @package _global_
# Seconds, for tests.
defaults:
  - override /optimiser: adam
profile:
  name: smoke
  width: 0.03125   # model.width: channel scale of the nets
  normalise: unit    # every modality at std ~1, as the twin-pretrained nets saw it
  input: {height: 48, width: 80}
  twin: {height: 60, width: 96, frames: [5, 5, 5, 5]}
  pretrain:
    seed: 0
    rooms: {train: 2, frames: 4, val: 1, val_frames: 2}
    iterations: 6
    val_every: 3
    lr: 1.0e-3
  system_metrics: false   # tracking.system_metrics: sample CPU, memory and GPU use
model:
  init: twin
  depth_from: d
train:
  iterations: 6
  val_every: 3
