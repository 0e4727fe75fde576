# Early fusion: colour concatenated with depth (4 channels) or HHA (6) at the input.
name: early
streams: 2
# First-layer initialisation from the NYUDv2 nets (FACTS §4): paper | code | caffe_mean.
init: paper
