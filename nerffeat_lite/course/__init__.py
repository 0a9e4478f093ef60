"""The notebook series as a course: one figure style, exercise checks, learner copies, the book."""
