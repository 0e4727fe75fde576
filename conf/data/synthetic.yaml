# The synthetic twin of the Trip data set, generated on first use and cached by its parameters.
defaults:
  - /schema_data_synthetic@_here_
  - _self_
name: synthetic
root: null              # null: <cache_dir>/twin-v<version>-seed<seed>-<H>x<W>-<frames>
cache_dir: ${oc.env:TRIP_EXP_DATA,data/cache}   # relative to the project root
seed: 0                 # the twin's own seed: `seed` (init, frame order) does not re-render it
height: ${profile.twin.height}   # the size the twin renders at; the nets see data.input
width: ${profile.twin.width}
frames: ${profile.twin.frames}             # per floor: ground, 2nd, 4th, 7th
depth_unit_m: 0.001     # the twin writes millimetres
depth8_unit_m: null     # 8-bit depth PNGs are refused unless this gives their unit (metres)
hha_folder: HHA_2       # HHA with the paper's floor limit (both written with the twin)
hha_root: null          # null: HHA folders inside each sequence; else <hha_root>/<sequence>/
on_bad_frame: error     # or skip: leave bad frames out, listed in one warning
