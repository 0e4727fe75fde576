# Mid fusion: the two streams' pool5 activations concatenated, then fc6, fc7 and the score.
defaults:
  - /schema_MidFusion@_here_
  - _self_
name: mid
# Its chosen point, Table I's row: the optimiser's rate high (the paper grid's first rate).
lr_choice: high
# Where the streams join: pool5 (the paper's text) or fc6 (the authors' code).
at: pool5
shared_dropout: 0.5  # dropout of the shared (new) layers
