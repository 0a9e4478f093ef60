"""What every exercise check shares: comparing arrays with a hint, the line printed on success."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["assert_close", "passed"]


def _as_array(value) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().double().numpy()
    return np.asarray(value, dtype=np.float64)


def assert_close(name: str, got, expected, atol: float = 1e-6, rtol: float = 1e-6) -> None:
    """Raise ``AssertionError`` naming ``name`` unless ``got`` matches ``expected`` (shape, value).

    Args:
        name: What is compared, in words (shown in the message).
        got, expected: Tensors, arrays or numbers.
        atol, rtol: Tolerances as in ``numpy.allclose``.
    """
    got_array, expected_array = _as_array(got), _as_array(expected)
    if got_array.shape != expected_array.shape:
        raise AssertionError(f"{name}: shape {got_array.shape}, expected {expected_array.shape}")
    if not np.all(np.isfinite(got_array)):
        raise AssertionError(f"{name}: contains NaN or infinity")
    if not np.allclose(got_array, expected_array, atol=atol, rtol=rtol):
        worst = np.unravel_index(np.argmax(np.abs(got_array - expected_array)), got_array.shape)
        raise AssertionError(
            f"{name}: differs from the expected value, most at index {tuple(map(int, worst))}: "
            f"{got_array[worst]:.6g} instead of {expected_array[worst]:.6g}"
        )


def passed(label: str, detail: str = "") -> None:
    """Print the line that tells a learner an exercise is solved."""
    print(f"Exercise {label} passed" + (f": {detail}" if detail else ""))
