# Colour. Only with fusion=none: every fusion already has colour as its first stream.
name: rgb
channels: 3
