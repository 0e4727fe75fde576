# @package _global_
# Small enough for all of Table I (each approach's default point, nets pretrained on the
# twin's rooms first) in under an hour on a 2-core laptop CPU.
defaults:
  - override /optimiser: adam
profile:
  name: cpu
  # 236 frames: twice the first design's, which the power report (python -m trip_exp.report.power)
  # found too few to resolve the claims (docs/evidence.md#the-design); each frame is its own
  # random view of its floor, so the first 118 are the same bytes as before.
  twin: {height: 270, width: 480, frames: [60, 64, 80, 32]}
  # The twin-pretrained nets (python -m trip_exp.pretraining), the stand-in for NYUDv2's.
  pretrain:
    seed: 0
    rooms: {train: 12, frames: 20, val: 3, val_frames: 10}
    iterations: 3000
    val_every: 250
    lr: 1.0e-3
    tripnet: {iterations: 1000, val_every: 100}   # TripNet's AlexNet: a step is 98 regions
  # TripNet's regions (a quarter of the 135-pixel frame height, 34 pixels) reach its AlexNet at
  # 115 pixels, half of AlexNet's 227: still magnified 3.4x (the paper profile's 135-pixel
  # regions at 227 are 1.7x), so they carry the same detail, at a quarter of 227's work
  # (benchmarks/tripnet.py). 115 keeps conv1's stride-4 grid exact: (115 - 11) / 4 = 26.
  tripnet_crop: 115
model:
  width: 0.0625   # channel scale of the nets (1 = the paper's)
  init: twin       # start from the twin-pretrained nets, made on first use; msra: from noise
  depth_from: d    # depth streams from the twin's depth net (from its HHA net they stay near
                   # the everything-is-trip predictor; see README); hha: the authors' rule
data:
  input: {height: 135, width: 240}   # the size frames reach the nets at
  normalise: unit   # every modality at std ~1, as the twin-pretrained nets saw it
tracking:
  system_metrics: false   # sample CPU, memory and GPU use of each approach run
train:
  iterations: 600   # fine-tuning: at 300 the best snapshots of early RGB-HHA and mid RGB-D
                    # fell at the end (measured; README); the best-validation snapshot is kept
  val_every: 25
