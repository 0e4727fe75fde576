# Late proportional fusion (MixDCNN): per-pixel confidence gating of the two streams.
name: late_prop
streams: 2
