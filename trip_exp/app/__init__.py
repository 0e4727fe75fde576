"""The command line's plumbing: Hydra callbacks, dry-run plans, signals."""
