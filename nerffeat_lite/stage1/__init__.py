"""Stage 1: fit a density + colour field to posed, segmented crops, save it, evaluate it."""
