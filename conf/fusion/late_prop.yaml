# Late proportional fusion (MixDCNN): per-pixel confidence gating of the two streams.
defaults:
  - /schema_FusionBase@_here_
  - _self_
name: late_prop
# Its chosen point, Table I's row: the optimiser's rate high (the paper grid's first rate).
lr_choice: high
