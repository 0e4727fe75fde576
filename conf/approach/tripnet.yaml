# @package _global_
# Table II row: TripNet, the earlier colour-only prototype.
defaults:
  - override /model: tripnet
