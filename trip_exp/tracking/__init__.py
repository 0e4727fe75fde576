"""Run bookkeeping: where runs live, what a run is, its lifecycle, dead runs, the read-only store
reader, the host's environment."""
