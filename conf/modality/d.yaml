# Raw depth (one channel, metres). With a fusion: RGB-D.
name: d
channels: 1
