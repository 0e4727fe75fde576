# trip_exp: one approach of the paper (fusion x modality) over its cross-validation folds.
# Groups: fusion, modality, model, data, folds, profile. `python -m trip_exp --help` lists them.
defaults:
  - schema_config
  - _self_
  - fusion: late_prop
  - modality: hha
  - model: fcn32s_vgg16
  - data: synthetic
  - folds: by_floor
  - optimiser: ???  # the profile chooses it (conf/profile/*.yaml)
  - tracking: local
  - profile: cpu   # sets the groups' sizes (model.width, data.input, ...) and the optimiser
  - override hydra/help: trip_exp

seed: 0
resume: true        # skip an approach already FINISHED with the same config hash
dry_run: false      # print what would run (approach, hyperparameters) and stop
grid: paper         # sweeps/grid_*: paper (the paper's grid) | default (the approach's default point only)
receipt: null       # multirun: write this JSON of the jobs' runs when all finished (dvc.yaml)

train:
  iterations: ???   # set by the profile
  val_every: ???
  device: auto      # cuda when there is one, else cpu
  amp: false        # bfloat16 autocast, CUDA or CPU (AMX/AVX512-BF16): faster, other rounding
  threads: null     # torch CPU threads per job (1 with hydra/launcher=joblib on 2 cores)
  channels_last: true   # NHWC activations: faster on CPU and GPU (benchmarks/train.py)
  fast_path: true       # the same nets with less work: FCN's zero margins trimmed, its head and
                        # upsampling as matmuls, fused Adam (models/vgg_fcn.py, benchmarks/train.py)
  stack: auto       # folds: train the approach's folds as one stacked net (torch.vmap), each
                    # its own frames, rate and snapshot; auto: on CUDA only; off: one by one

hydra:
  callbacks:
    sweep:
      _target_: trip_exp.app.callbacks.SweepCallback
  job:
    name: trip_exp
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S.%f}  # to the microsecond: jobs started in the same
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S.%f}  # second keep their own folders (status files)
