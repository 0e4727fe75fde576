# Seconds, for tests.
name: smoke
width: 0.03125   # model.width: channel scale of the nets
input: {height: 48, width: 80}
twin: {height: 60, width: 96, frames: [5, 5, 5, 5]}
