"""Score a BOP results file against a split's ground truth: per object, clean / occluded / all.

Evaluation reads ``scene_gt.json`` (``scene_gt_info.json`` if present), ``models/`` and the
results file. Each ground-truth instance gets at most one estimate (best score first, to the
instance it fits best); a missing estimate counts as wrong. AR is the mean of AR_MSSD and
AR_MSPD: VSD is not computed, so AR is not comparable with published BOP scores.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nerffeat_lite.bop import (
    BopDataset,
    BopError,
    BopFrame,
    ModelInfo,
    PoseEstimate,
    load_model_points,
    load_models_info,
    load_rgb,
    read_results_csv,
)
from nerffeat_lite.evaluation.metrics import PoseErrors, pose_errors, symmetry_transforms
from nerffeat_lite.evaluation.recall import summarise

__all__ = ["CLEAN_VISIB_FRACT", "ObjectScores", "format_table", "score_results"]

CLEAN_VISIB_FRACT = 0.95
"""Views with at least this visible fraction count as "clean", the rest "occluded"."""


@dataclass(frozen=True)
class ObjectScores:
    """One object's recalls.

    Attributes:
        obj_id: the object.
        rows: ``("clean" | "occluded" | "all", summary)`` pairs, each summary
            `nerffeat_lite.evaluation.recall.summarise`'s dict (clean and occluded only when
            every instance has a ``visib_fract``).
        note: a one-line description (instances, diameter, image width, the split used).
    """

    obj_id: int
    rows: list[tuple[str, dict]]
    note: str


_COLUMNS = (
    ("count", "count", "{:d}"),
    ("ADD(0.1d)", "add_recall", "{:.3f}"),
    ("ADD-S(0.1d)", "adds_recall", "{:.3f}"),
    ("AR_MSSD", "ar_mssd", "{:.3f}"),
    ("AR_MSPD", "ar_mspd", "{:.3f}"),
    ("AR", "ar", "{:.3f}"),
)


def _match(
    estimates: list[PoseEstimate],
    instances: list[BopFrame],
    errors_of: Callable[[PoseEstimate, BopFrame], PoseErrors],
) -> list[PoseErrors]:
    """The errors of each ground-truth instance of one object in one image.

    Estimates are taken best score first; each goes to the unmatched instance it fits best
    (smallest MSSD). With one instance per image this is: the highest-scoring estimate, or a miss.
    """
    result: list[PoseErrors | None] = [None] * len(instances)
    for estimate in sorted(estimates, key=lambda e: -e.score):
        unmatched = [i for i, found in enumerate(result) if found is None]
        if not unmatched:
            break
        candidates = {i: errors_of(estimate, instances[i]) for i in unmatched}
        best = min(candidates, key=lambda i: candidates[i].mssd)
        result[best] = candidates[best]
    return [PoseErrors.missing() if found is None else found for found in result]


def format_table(rows: list[tuple[str, dict]]) -> str:
    """Format ``(name, summarise(...))`` rows as a fixed-width table."""
    lines = [f"{'':<10}" + "".join(f"{title:>13}" for title, _, _ in _COLUMNS)]
    for name, summary in rows:
        cells = "".join(f"{fmt.format(summary[key]):>13}" for _, key, fmt in _COLUMNS)
        lines.append(f"{name:<10}" + cells)
    return "\n".join(lines)


def _score_object(
    estimates: list[PoseEstimate],
    frames: list[BopFrame],
    info: ModelInfo,
    points: np.ndarray,
    width: int,
) -> tuple[list[tuple[str, dict]], str]:
    """Summaries of one object's estimates against its ground-truth instances.

    Args:
        estimates: the results file's estimates of this object.
        frames: its ground-truth instances (frames with ``T_m2c``) in the evaluated scenes.
        info: its ``models_info.json`` entry.
        points: ``(N, 3)`` model points, mm.
        width: image width, pixels (MSPD thresholds scale with it).

    Returns:
        ``(rows, note)``: ``("clean" | "occluded" | "all", summary)`` rows (clean and occluded
        only when every instance has a ``visib_fract``) and a one-line description.
    """
    symmetries = symmetry_transforms(info)

    def errors_of(estimate: PoseEstimate, frame: BopFrame) -> PoseErrors:
        T = frame.T_m2c
        return pose_errors(
            estimate.R,
            estimate.t,
            T[:3, :3],
            T[:3, 3],
            points,
            frame.K,
            info,
            symmetries=symmetries,
        )

    by_image: dict[tuple[int, int], list[PoseEstimate]] = defaultdict(list)
    for estimate in estimates:
        by_image[estimate.scene_id, estimate.im_id].append(estimate)
    instances: dict[tuple[int, int], list[BopFrame]] = defaultdict(list)
    for frame in frames:
        instances[frame.scene_id, frame.im_id].append(frame)
    records: list[tuple[float | None, PoseErrors]] = []
    for image, image_frames in instances.items():
        matched = _match(by_image.get(image, []), image_frames, errors_of)
        records += [(f.visib_fract, e) for f, e in zip(image_frames, matched, strict=True)]

    subsets = []
    note = (
        f"{len(records)} ground-truth instances, diameter {info.diameter:.1f} mm, "
        f"image width {width} px"
    )
    if all(visib is not None for visib, _ in records):
        subsets += [
            ("clean", [e for visib, e in records if visib >= CLEAN_VISIB_FRACT]),
            ("occluded", [e for visib, e in records if visib < CLEAN_VISIB_FRACT]),
        ]
        note += f"; clean: visib_fract >= {CLEAN_VISIB_FRACT}"
    else:
        note += "; no scene_gt_info.json, so no clean/occluded split"
    subsets.append(("all", [e for _, e in records]))
    ignored = sum(len(v) for k, v in by_image.items() if k not in instances)
    if ignored:
        note += f"; {ignored} estimates in images without the object ignored"
    rows = [(name, summarise(s, info.diameter, width)) for name, s in subsets if s]
    return rows, note


def score_results(
    dataset_dir: str | Path, split: str, results: str | Path
) -> tuple[list[PoseEstimate], list[int], list[ObjectScores]]:
    """Score every object named in a results CSV on its scenes of the split.

    Every input (results, ground truth, models, one image per object for its width) is read
    before anything is computed.

    Returns:
        ``(estimates, scene_ids, scores)``: the file's estimates, the scenes they name, and one
        `ObjectScores` per object, by obj_id (empty when the file holds no estimate).

    Raises:
        BopError: for a missing or malformed file, or an object without a models_info entry.
    """
    results = Path(results)
    estimates = read_results_csv(results)
    dataset = BopDataset(dataset_dir, split)
    if not estimates:
        return [], [], []
    scenes = sorted({e.scene_id for e in estimates})
    obj_ids = sorted({e.obj_id for e in estimates})
    infos = load_models_info(dataset_dir)
    missing = [obj_id for obj_id in obj_ids if obj_id not in infos]
    if missing:
        raise BopError(
            Path(dataset_dir) / "models" / "models_info.json",
            f"no entry for obj_id {missing[0]} (named in {results})",
        )
    gt = {obj_id: dataset.frames(obj_id, scenes, require=()) for obj_id in obj_ids}
    points = {obj_id: load_model_points(dataset_dir, obj_id) for obj_id in obj_ids}
    widths = {obj_id: load_rgb(gt[obj_id][0].rgb_path).shape[1] for obj_id in obj_ids}
    scores = []
    for obj_id in obj_ids:
        rows, note = _score_object(
            [e for e in estimates if e.obj_id == obj_id],
            gt[obj_id],
            infos[obj_id],
            points[obj_id],
            widths[obj_id],
        )
        scores.append(ObjectScores(obj_id, rows, note))
    return estimates, scenes, scores
