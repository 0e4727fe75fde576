# Mid fusion: the two streams' pool5 activations concatenated, then fc6, fc7 and the score.
defaults:
  - /schema_fusion_mid@_here_
  - _self_
name: mid
# Where the streams join: pool5 (the paper's text) or fc6 (the authors' code).
at: pool5
shared_dropout: 0.5  # dropout of the shared (new) layers
