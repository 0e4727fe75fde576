# Early fusion: colour concatenated with depth (4 channels) or HHA (6) at the input.
defaults:
  - /schema_fusion_early@_here_
  - _self_
name: early
streams: 2
# First-layer initialisation from the NYUDv2 nets (FACTS §4): paper | code | caffe_mean.
init: paper
