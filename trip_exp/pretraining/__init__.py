"""The twin-pretrained nets, the CPU stand-in for the NYUDv2 FCN-32s the paper starts every
stream from: rooms the twin renders, labelled by surface, and an FCN-32s trained on them per
modality. Its own result code (the pretrain stage); experiments read its nets as files."""
