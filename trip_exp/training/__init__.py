"""How nets learn: the Caffe-style loop, K nets stacked in one computation, the starting weights
and the twin-pretrained nets."""
