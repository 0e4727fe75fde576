# trip_exp: one approach of the paper (fusion x modality) over its cross-validation folds.
# Groups: fusion, modality, model, data, folds, profile. `python -m trip_exp --help` lists them.
defaults:
  - _self_
  - fusion: late_prop
  - modality: hha
  - model: fcn32s_vgg16
  - data: synthetic
  - folds: by_floor
  - optimiser: sgd_caffe
  - profile: cpu   # picks the optimiser too; an explicit optimiser=... wins

seed: 0

train:
  iterations: ???   # set by the profile
  val_every: ???
  device: auto      # cuda when there is one, else cpu
  amp: false        # bfloat16 autocast, on CUDA only

hydra:
  job:
    name: trip_exp
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
