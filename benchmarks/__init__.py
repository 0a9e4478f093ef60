"""Benchmarks of nerffeat_lite, run as modules from the repository root.

Three groups: `benchmarks.targets` (the stages' targets: accuracy and time), `benchmarks.speed`
(timings behind the defaults) and `benchmarks.diagnostics` (where the errors come from). Each
module prints its figures, asserts nothing and saves them as a JSON record
(`benchmarks.common.save_json`); see benchmarks/README.md.
"""
