# trip_exp: one approach of the paper (fusion x modality) over its cross-validation folds.
# Groups: fusion, modality, model, data, folds, profile. `python -m trip_exp --help` lists them.
defaults:
  - fusion: late_prop
  - modality: hha
  - model: fcn32s_vgg16
  - data: synthetic
  - folds: by_floor
  - profile: cpu
  - _self_

seed: 0

hydra:
  job:
    name: trip_exp
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
