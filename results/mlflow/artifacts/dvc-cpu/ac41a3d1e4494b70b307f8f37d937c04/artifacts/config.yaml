fusion:
  name: none
  lr_choice: low
modality:
  name: rgb
  channels: 3
model:
  name: fcn32s_vgg16
  width: 0.0625
  dropout: 0.5
  init: weights
  depth_from: d
  weights:
    rgb: data/pretrained/rgb.pt
    hha: data/pretrained/hha.pt
    d: data/pretrained/d.pt
    tripnet: null
data:
  name: synthetic
  root: data/twin
  depth_unit_m: 0.001
  depth8_unit_m: null
  hha_folder: HHA_2
  hha_root: data/hha
  on_bad_frame: error
  input:
    height: 135
    width: 240
  normalise: unit
  cache_dir: data/cache
  seed: 0
  height: 270
  width: 480
  frames:
  - 60
  - 64
  - 80
  - 32
folds:
  name: by_floor
  test: all
  val_fraction: 0.1
  table: I
optimiser:
  name: adam
  lr_choice: low
  lrs:
    high: 0.001
    low: 0.0001
  lr: 0.0001
  weight_decay: 0.0005
  bias_lr_mult: 2.0
  final_lr_mult: 5.0
  first_lr_mult: 4.0
  shared_lr_mult: 2.0
  loss: mean
  betas:
  - 0.9
  - 0.999
profile:
  name: cpu
  twin:
    height: 270
    width: 480
    frames:
    - 60
    - 64
    - 80
    - 32
  pretrain:
    seed: 0
    rooms:
      train: 12
      frames: 20
      val: 3
      val_frames: 10
    iterations: 3000
    val_every: 250
    lr: 0.001
    tripnet:
      iterations: 1000
      val_every: 100
  tripnet_crop: 115
tracking:
  name: local
  uri: null
  experiment: dvc-cpu
  timeout_s: 60.0
  system_metrics: false
train:
  iterations: 600
  val_every: 25
  device: auto
  amp: false
  threads: 1
  channels_last: true
  fast_path: true
  stack: auto
seed: 0
resume: true
dry_run: false
grid: default
receipt: results/runs/none.json
grids:
  paper:
    lr_choice: high,low
    final_lr_mult: 5,10
