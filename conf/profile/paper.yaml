# @package _global_
# The paper's setting: full resolution, VGG16 at width 1, Caffe SGD (needs a GPU and
# NYUDv2 weights: model.weights.rgb=... model.weights.hha=...).
defaults:
  - override /optimiser: sgd_caffe
profile:
  name: paper
  width: 1.0   # model.width: channel scale of the nets
  input_scale: 1.0   # Caffe's 0..255 scale, as the NYUDv2 weights expect
  input: {height: 540, width: 960}
  twin: {height: 540, width: 960, frames: [30, 32, 40, 16]}
train:
  iterations: 5000
  val_every: 50
