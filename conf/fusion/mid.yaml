# Mid fusion: the two streams' pool5 activations concatenated, then fc6, fc7 and the score.
name: mid
streams: 2
