# VGG16 FCN-32s (Long et al.), the paper's net for every approach. width 1 = the paper's
# channel counts (134M parameters); the profile sets `width` (scaled down for CPU runs).
defaults:
  - /schema_FCNConfig@_here_
  - _self_
name: fcn32s_vgg16
dropout: 0.5
# How the streams start, `model.init`, is the profile's choice (cpu and smoke: twin, paper:
# weights): weights (the files below), twin (the twin-pretrained nets of the profile, made on
# first use: python -m trip_exp.pretraining) or msra (noise, which the paper never did).
# Depth streams start from the HHA net (hha: the authors' code, conv1_1 averaged over its
# three inputs) or from a depth net (d: model.weights.d, or the twin's depth net).
depth_from: hha
# Local NYUDv2 FCN-32s checkpoints (.caffemodel or a state dict with Caffe layer names):
# colour streams start from `rgb`, HHA streams from `hha`, depth streams from `depth_from`.
# null = msra noise. `tripnet` is TripNet's (conf/model/tripnet.yaml): no FCN stream reads it.
weights:
  rgb: null
  hha: null
  d: null
  tripnet: null
