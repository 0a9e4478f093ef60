"""Inference: CNN features -> matches to the feature cloud -> PnP-RANSAC -> object pose."""
