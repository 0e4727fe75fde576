# Table I: 4-fold cross-validation, testing on one floor and training on the other three.
# A share of the training floors' frames is held out for validation (the authors held out
# 8-10, giving 79/77/70/92 training frames), drawn with the run's seed.
name: by_floor
test: all               # every sequence is the test floor of one fold
val_fraction: 0.1
table: I                # the paper's table these folds make (run names, the report's rows)
