# @package _global_
# TripNet (McMahon et al. 2015), Table II's earlier prototype: AlexNet classifying square
# image regions, region scores painted back into a pixel map. Colour only, no fusion, so
# choosing it also chooses fusion=none modality=rgb.
defaults:
  - /schema_TripNetConfig@model
  - _self_
  - override /fusion: none
  - override /modality: rgb
model:
  name: tripnet
  lr_choice: high  # its chosen point, Table II's row: the optimiser's rate
  dropout: 0.5
  region: 0.25   # region side as a fraction of the image height
  overlap: 0.5   # between neighbouring regions
  crop: ${profile.tripnet_crop}  # regions are resized to crop x crop, AlexNet's input (227 at the
                                 # paper profile; the profile sets it)
  depth_from: hha
  weights: {rgb: null, hha: null, d: null, tripnet: null}  # it reads `tripnet`: its AlexNet
