# VGG16 FCN-32s (Long et al.), the paper's net for every approach. width 1 = the paper's
# channel counts (134M parameters); the profile scales it down for CPU runs.
name: fcn32s_vgg16
width: ${profile.width}
dropout: 0.5
# Local NYUDv2 FCN-32s checkpoints (.caffemodel or a state dict with Caffe layer names):
# colour streams start from `rgb`, depth and HHA streams from `hha`. null = msra noise.
weights:
  rgb: null
  hha: null
