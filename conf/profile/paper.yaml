# @package _global_
# The paper's setting: full resolution, VGG16 at width 1, Caffe SGD (needs a GPU and
# NYUDv2 weights: model.weights.rgb=... model.weights.hha=...).
defaults:
  - override /optimiser: sgd_caffe
profile:
  name: paper
  twin: {height: 540, width: 960, frames: [30, 32, 40, 16]}
  # Only for `model.init=twin` (a full-width twin-pretrained net; hours on a GPU).
  pretrain:
    seed: 0
    rooms: {train: 40, frames: 25, val: 5, val_frames: 10}
    iterations: 20000
    val_every: 1000
    lr: 1.0e-4
model:
  width: 1.0   # channel scale of the nets (1 = the paper's)
  init: weights   # the NYUDv2 files in model.weights.*
data:
  input: {height: 540, width: 960}   # the size frames reach the nets at
  normalise: caffe   # Caffe NYUDv2 preprocessing, as the NYUDv2 weights expect
tracking:
  system_metrics: true   # sample CPU, memory and GPU use of each approach run
train:
  iterations: 5000
  val_every: 50
