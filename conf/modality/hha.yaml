# HHA: horizontal disparity, height above ground, angle with gravity. With a fusion: RGB-HHA.
name: hha
channels: 3
