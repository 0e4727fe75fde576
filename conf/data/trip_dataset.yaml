# The real Trip data set (McMahon et al. 2017) in its published layout:
# <root>/<sequence>/{colour,depth,labels,HHA,HHA_2}/.
name: trip_dataset
root: ???               # the folder holding the four floor sequences
depth_unit_m: 0.001     # not published; Kinect 2 recorders usually write millimetres
hha_folder: HHA_2       # HHA with the paper's floor limit
on_bad_frame: error     # or skip: leave bad frames out, listed in one warning
