# Table II: train on the 2nd, 4th and 7th floors, test on the ground floor; one fold.
name: ground_floor
test: [groundfloor]     # each entry matches one sequence name (case-insensitive substring)
val_fraction: 0.1
table: II               # the paper's table these folds make (run names, the report's rows)
