# python -m trip_exp.pretraining: the twin-pretrained FCN-32s of one modality (rgb, hha or d), the
# CPU stand-in for the NYUDv2 nets; with model=tripnet, TripNet's AlexNet (the stand-in for
# ImageNet's). The profile's `pretrain` block holds its settings.
defaults:
  - schema_pretrain
  - fusion: none       # one stream; there for model=tripnet's `override /fusion`
  - modality: rgb
  - model: fcn32s_vgg16
  - optimiser: adam    # there for the profiles' `override /optimiser`; the pretraining's own recipe is
                       # conf/optimiser/adam.yaml whatever this says (pretraining/pretrain.py)
  - tracking: local
  - profile: cpu
  - optional net: null  # conf/net: one of the pretrained nets by name (rgb, hha, d, tripnet)
  - _self_
  - override hydra/help: pretrain

out: null       # where to write the weights (and a .json beside them)
out_dir: null   # or: write <out_dir>/<modality>.pt; both null: the cache that model.init=twin reads

tracking:
  experiment: trip_exp-pretrain-${profile.name}

train:
  device: auto
  amp: false
  threads: null
  channels_last: true
  fast_path: true

hydra:
  callbacks:
    store:  # parallel jobs must not create a fresh sqlite store at once
      _target_: trip_exp.app.callbacks.StoreCallback
  job:
    name: pretrain
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S.%f}-pretrain
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S.%f}-pretrain
