# The real Trip data set (McMahon et al. 2017) in its published layout:
# <root>/<sequence>/{colour,depth,labels,HHA,HHA_2}/.
defaults:
  - /schema_data_trip_dataset@_here_
  - _self_
name: trip_dataset
root: ???               # the folder holding the four floor sequences
depth_unit_m: 0.001     # not published; Kinect 2 recorders usually write millimetres
depth8_unit_m: null     # 8-bit depth PNGs are refused unless this gives their unit (metres)
hha_folder: HHA_2       # HHA with the paper's floor limit
hha_root: null          # null: HHA folders inside each sequence; else <hha_root>/<sequence>/
on_bad_frame: error     # or skip: leave bad frames out, listed in one warning
# HHA is made beforehand by `python -m trip_exp.data hha` (its --camera and --floor-limit).
