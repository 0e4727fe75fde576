# @package _global_
# The paper's setting: full resolution, VGG16 at width 1, Caffe SGD (needs a GPU and
# NYUDv2 weights: model.weights.rgb=... model.weights.hha=...).
defaults:
  - override /optimiser: sgd_caffe
profile:
  name: paper
  width: 1.0   # model.width: channel scale of the nets
  normalise: caffe   # Caffe NYUDv2 preprocessing, as the NYUDv2 weights expect
  input: {height: 540, width: 960}
  twin: {height: 540, width: 960, frames: [30, 32, 40, 16]}
  # Only for `model.init=twin` (a full-width twin-pretrained net; hours on a GPU).
  pretrain:
    seed: 0
    rooms: {train: 40, frames: 25, val: 5, val_frames: 10}
    iterations: 20000
    val_every: 1000
    lr: 1.0e-4
  system_metrics: true   # tracking.system_metrics: sample CPU, memory and GPU use
model:
  init: weights   # the NYUDv2 files in model.weights.*
train:
  iterations: 5000
  val_every: 50
