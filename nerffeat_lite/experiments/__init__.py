"""Experiments: ablation rows, degraded masks, and the headless runner of the notebook series."""
