# Late overlay: the two single-modality nets' predictions added where depth was recorded,
# colour's elsewhere. Trains nothing of its own.
name: late_overlay
streams: 2
# probabilities: mean of the two softmax outputs; scores: sum of the class scores.
combine: probabilities
