"""One approach over its folds: the glue from config to logged fold runs."""
