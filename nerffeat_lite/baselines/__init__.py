"""Baselines the paper compares with: per-pixel coordinate regression and one-stage training."""
