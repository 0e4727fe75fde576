# Caffe's SGD as the paper ran it (docs/facts.md §5): fixed rate, momentum 0.99, weight decay 5e-4,
# biases at twice the rate and without decay, per-layer rate multipliers, summed loss.
defaults:
  - /schema_optimiser_sgd_caffe@_here_
  - _self_
name: sgd_caffe
lr_choice: ${oc.select:model.lr_choice,${oc.select:fusion.lr_choice,high}}  # the approach's point (conf/fusion, conf/model); a grid sets it
lrs: {high: 1.0e-10, low: 1.0e-12}
lr: ${.lrs.${.lr_choice}}  # or set optimiser.lr directly (the authors' final runs: docs/facts.md §5)
momentum: 0.99
weight_decay: 5.0e-4
bias_lr_mult: 2
final_lr_mult: 5           # score layers; grid 5 | 10
first_lr_mult: 4           # early fusion's conv1_1; grid 4 | 10
shared_lr_mult: 2          # mid fusion's new layers; grid 2 | 5
loss: sum                  # sum (the paper) | mean (rate x pixels, decay / pixels: same steps)
