"""Each query feature's best match among a cloud's features by dot product (the InfoNCE score).

The similarity matrix of a crop's pixels against the feature cloud is large (400 pixels x 13,000
points is 21 MB of float32), and written whole it leaves the CPU's caches before the argmax reads
it back. `best_matches` computes it in blocks of rows that stay in cache: the same matches,
faster (see docs/decisions.md).
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["MATCH_BLOCK_ROWS", "best_matches"]

# Rows (queries) per block: 32 x 13,000 float32 similarities are 1.7 MB.
MATCH_BLOCK_ROWS = 32


@torch.no_grad()
def best_matches(
    queries: torch.Tensor, keys_t: torch.Tensor, block_rows: int = MATCH_BLOCK_ROWS
) -> tuple[torch.Tensor, torch.Tensor]:
    """The key with the largest dot product for each query.

    Args:
        queries: ``(M, F)`` query features (computed in float32).
        keys_t: ``(F, N)`` key features, transposed (contiguous: the faster matmul), N >= 1.
        block_rows: queries per block of the similarity matrix.

    Returns:
        ``(M,)`` float32 best scores (the dot products) and ``(M,)`` int64 indices into the
        keys. Ties go to the lowest index, as ``numpy.argmax``.
    """
    if queries.ndim != 2 or keys_t.ndim != 2 or queries.shape[1] != keys_t.shape[0]:
        raise ValueError(
            f"queries (M, F) and keys_t (F, N) must share F, got {tuple(queries.shape)} and "
            f"{tuple(keys_t.shape)}"
        )
    if keys_t.shape[1] == 0:
        raise ValueError("keys_t holds no keys (N = 0)")
    if block_rows < 1:
        raise ValueError(f"block_rows must be >= 1, got {block_rows}")
    queries, keys_t = queries.float(), keys_t.float()  # no copies when already float32
    count = queries.shape[0]
    index = np.empty(count, dtype=np.int64)
    scores = np.empty(count, dtype=np.float32)
    for start in range(0, count, block_rows):
        similarity = (queries[start : start + block_rows] @ keys_t).numpy()
        best = similarity.argmax(axis=1)  # numpy's argmax: ~5x torch's on these shapes
        index[start : start + len(best)] = best
        scores[start : start + len(best)] = similarity[np.arange(len(best)), best]
    return torch.from_numpy(scores), torch.from_numpy(index)
