# Late proportional fusion (MixDCNN): per-pixel confidence gating of the two streams.
defaults:
  - /schema_fusion_late_prop@_here_
  - _self_
name: late_prop
