# Early fusion: colour concatenated with depth (4 channels) or HHA (6) at the input.
name: early
streams: 2
