# Small enough for all of Table I on a laptop CPU.
name: cpu
width: 0.0625   # model.width: channel scale of the nets
input: {height: 135, width: 240}
twin: {height: 270, width: 480, frames: [30, 32, 40, 16]}
