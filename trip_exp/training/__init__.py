"""How nets learn: the Caffe-style loop (`loop`) and K nets of one architecture trained as one
stacked computation (`stacked`). Where a net starts is the pipeline's business
(`pipeline.fold.start_weights`); the twin-pretrained nets are made in `trip_exp.pretraining`."""
