"""How nets learn: the Caffe-style loop (`loop`) and K nets of one architecture trained as one
stacked computation (`stacked`), both told what to do by a `loop.TrainSettings` value that the
caller makes from its config (`TrainSettings.from_config`) or its own recipe, never by a config.
Where a net starts is the pipeline's business (`pipeline.fold.start_weights`); the
twin-pretrained nets are made in `trip_exp.pretraining`."""
