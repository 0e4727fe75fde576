# The paper's setting: full resolution, VGG16 at width 1 (needs a GPU).
name: paper
width: 1.0   # model.width: channel scale of the nets
input: {height: 540, width: 960}
twin: {height: 540, width: 960, frames: [30, 32, 40, 16]}
