"""The paper's metrics from per-frame counts, and scoring saved predictions."""
