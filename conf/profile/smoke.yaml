# Seconds, for tests.
name: smoke
input: {height: 48, width: 80}
twin: {height: 60, width: 96, frames: [5, 5, 5, 5]}
