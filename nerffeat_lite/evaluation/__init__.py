"""Evaluation: BOP pose-error metrics and scoring an estimator on a test split (reads the CAD
model)."""
