# Early fusion: colour concatenated with depth (4 channels) or HHA (6) at the input.
defaults:
  - /schema_fusion_early@_here_
  - _self_
name: early
# First-layer initialisation from the NYUDv2 nets (docs/facts.md §4): paper | code | caffe_mean.
init: paper
