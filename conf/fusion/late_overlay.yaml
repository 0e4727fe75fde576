# Late overlay: the two single-modality nets' predictions added where depth was recorded,
# colour's elsewhere. Trains nothing of its own.
defaults:
  - /schema_LateOverlayFusion@_here_
  - _self_
name: late_overlay
# Its chosen point, Table I's row: the optimiser's rate low, the rate of the `none` nets it combines.
lr_choice: low
# probabilities: mean of the two softmax outputs; scores: sum of the class scores.
combine: probabilities
