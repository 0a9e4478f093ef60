"""Targets: the stages' accuracy and time against the series' targets (stage 1, stage 2, pose
inference), and inference settings side by side on the same models."""
