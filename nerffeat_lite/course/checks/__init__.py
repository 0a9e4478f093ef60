"""Exercise checks, one module per notebook (``lesson01`` checks ``01_volume_rendering``).

Each check compares a learner's answer with an independent computation and raises
``AssertionError`` with a hint when it is wrong; it prints one line when it passes.
"""
