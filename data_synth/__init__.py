"""Tiny procedural objects rendered on the CPU into a BOP-format dataset.

Example:
    >>> from data_synth import SynthConfig, generate_dataset
    >>> generate_dataset("outputs/synth", SynthConfig(seed=0))  # doctest: +SKIP
"""

from data_synth.config import SynthConfig
from data_synth.generate import generate_dataset
from data_synth.objects import OBJECT_NAMES, make_object

__all__ = ["OBJECT_NAMES", "SynthConfig", "generate_dataset", "make_object"]
