# Adam for small nets trained from random initialisation on a CPU (the cpu and smoke
# profiles): Caffe's tiny SGD rates assume pre-trained NYUDv2 weights. The paper's grid keeps
# its shape: two rates (high | low) x the same per-layer multipliers.
defaults:
  - /schema_optimiser_adam@_here_
  - _self_
name: adam
lr_choice: ${oc.select:model.lr_choice,${oc.select:fusion.lr_choice,high}}  # the approach's point (conf/fusion, conf/model); a grid sets it
lrs: {high: 1.0e-3, low: 1.0e-4}
lr: ${.lrs.${.lr_choice}}
betas: [0.9, 0.999]
weight_decay: 5.0e-4
bias_lr_mult: 2
final_lr_mult: 5
first_lr_mult: 4
shared_lr_mult: 2
loss: mean                 # Adam's steps do not depend on the loss scale; mean keeps decay in proportion
