# Late overlay: the two single-modality nets' predictions added where depth was recorded,
# colour's elsewhere. Trains nothing of its own.
defaults:
  - /schema_fusion_late_overlay@_here_
  - _self_
name: late_overlay
# probabilities: mean of the two softmax outputs; scores: sum of the class scores.
combine: probabilities
