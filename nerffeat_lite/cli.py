"""Command line: fit a run on a BOP train split, predict poses on a split, evaluate the results.

Usage::

    python -m nerffeat_lite fit --dataset DIR --obj-id ID --out RUN [--profile quick|full]
        [--seed N] [--device cpu|cuda]
    python -m nerffeat_lite predict --run RUN --dataset DIR --split test --obj-id ID
        --out results.csv [--scenes 1,2] [--mask predicted|gt] [--depth]
    python -m nerffeat_lite evaluate --dataset DIR --split test --results results.csv

What each command reads is the method's contract (weak labels, no CAD model):

- ``fit`` reads the train split only: rgb, mask_visib, ``scene_camera.json`` and
  ``scene_gt.json`` (for the poses relative to the first view). Never ``models/``.
- ``predict`` reads rgb and ``scene_camera.json`` of every image of the chosen scenes, plus depth
  with ``--depth`` and mask_visib with ``--mask gt``. Never ``scene_gt*.json`` nor ``models/``.
- ``evaluate`` reads ``scene_gt.json`` (``scene_gt_info.json`` if present), ``models/`` and the
  results file.

A run folder holds ``stage1.pt``, ``stage2.pt``, ``cloud.pt`` (the feature cloud's points) and
``run.json``. ``run.json`` is written last, so a folder without it is not a run.

Bad input (a missing or malformed file, an unknown obj_id, a folder that is not a run, bad
arguments) prints one line ``error: <path>: <problem>`` on stderr and exits with code 2, before
any long work and without writing output. Other exceptions are bugs and keep their traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import re
import sys
import textwrap
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from nerffeat_lite.atomic import atomic_write
from nerffeat_lite.bop import (
    BopDataset,
    BopError,
    BopFrame,
    ModelInfo,
    PoseEstimate,
    load_depth,
    load_mask,
    load_model_points,
    load_models_info,
    load_rgb,
    read_results_csv,
    validate,
    write_results_csv,
)
from nerffeat_lite.bop import fields as bop_fields
from nerffeat_lite.bop.jsonfile import read_json
from nerffeat_lite.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from nerffeat_lite.config import PROFILES, preset
from nerffeat_lite.errors import FileProblem
from nerffeat_lite.evaluation.metrics import PoseErrors, pose_errors, summarise, symmetry_transforms
from nerffeat_lite.inference.estimator import PoseEstimator
from nerffeat_lite.stage1.artifacts import load_stage1, save_stage1
from nerffeat_lite.stage1.train import fit_stage1
from nerffeat_lite.stage2.artifacts import load_stage2, save_stage2
from nerffeat_lite.stage2.evaluate import FeatureCloud, feature_cloud
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.stage2.train import Stage2Model, fit_stage2
from nerffeat_lite.views import load_views

__all__ = [
    "CLEAN_VISIB_FRACT",
    "RUN_FILES",
    "RUN_FORMAT",
    "build_parser",
    "main",
    "parse_scenes",
    "read_run",
]

PROG = "python -m nerffeat_lite"

#: The ``format`` entry of ``run.json``.
RUN_FORMAT = "nerffeat-lite-run/1"

#: The files of a run folder, in the order `fit` writes them (``run.json`` last).
RUN_FILES = ("stage1.pt", "stage2.pt", "cloud.pt", "run.json")
_STAGE1, _STAGE2, _CLOUD, _RUN_JSON = RUN_FILES

#: Views with at least this visible fraction count as "clean" in `evaluate`, the rest "occluded".
CLEAN_VISIB_FRACT = 0.95

# The temporary files `atomic_write` leaves behind when a fit is killed while saving.
_TEMPORARY = re.compile(r"^\.(" + "|".join(map(re.escape, RUN_FILES)) + r")\.[0-9a-f]{32}\.tmp$")
_MASK_NAME = re.compile(r"^(\d{6})_(\d{6})\.png$")


# --------------------------------------------------------------------------------------------
# Arguments


class _OneLineParser(argparse.ArgumentParser):
    """Argument parser whose usage errors are one line on stderr (exit code 2)."""

    def error(self, message: str) -> None:
        message = " ".join(message.split())
        self.exit(2, f"error: {message} (see: {self.prog} --help)\n")


def _non_negative_int(text: str) -> int:
    """An argparse type: a non-negative decimal integer."""
    if not (text.isascii() and text.strip().isdigit()):
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return int(text)


def parse_scenes(text: str) -> list[int]:
    """Parse ``--scenes``: comma-separated non-negative scene ids, e.g. ``"1,2"``.

    Args:
        text: The argument.

    Returns:
        The ids, sorted, without repeats.

    Raises:
        argparse.ArgumentTypeError: For an empty list, an empty item or a non-integer item.
    """
    items = [item.strip() for item in text.split(",")]
    if not all(item.isascii() and item.isdigit() for item in items):
        raise argparse.ArgumentTypeError(
            f"must be comma-separated scene ids such as 1,2, got {text!r}"
        )
    return sorted({int(item) for item in items})


def _device(text: str) -> str:
    """An argparse type: ``cpu``, or ``cuda`` when CUDA is available."""
    if text not in ("cpu", "cuda"):
        raise argparse.ArgumentTypeError(f"must be cpu or cuda, got {text!r}")
    if text == "cuda" and not torch.cuda.is_available():
        raise argparse.ArgumentTypeError(
            "cuda is not available here (torch.cuda.is_available() is False); use --device cpu"
        )
    return text


def build_parser() -> argparse.ArgumentParser:
    """The parser of the three commands; each sets ``handler`` to the function that runs it."""
    parser = _OneLineParser(prog=PROG, description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    fit = commands.add_parser("fit", help="fit stages 1 and 2 on a train split (no CAD model)")
    fit.add_argument("--dataset", required=True, help="BOP dataset folder (its train/ is read)")
    fit.add_argument("--obj-id", required=True, type=_non_negative_int, help="object id")
    fit.add_argument("--out", required=True, help="run folder to write (new, empty or a run)")
    fit.add_argument("--profile", choices=PROFILES, default="full", help="preset (default full)")
    fit.add_argument("--seed", type=_non_negative_int, help="seed (default: the preset's)")
    fit.add_argument(
        "--device",
        type=_device,
        default="cpu",
        metavar="{cpu,cuda}",
        help="cpu (default); cuda is refused when unavailable (the models run on the CPU)",
    )
    fit.set_defaults(handler=_fit)

    predict = commands.add_parser("predict", help="estimate poses, write a BOP results CSV")
    predict.add_argument("--run", required=True, help="run folder written by fit")
    predict.add_argument("--dataset", required=True, help="BOP dataset folder")
    predict.add_argument("--split", default="test", help="split folder (default test)")
    predict.add_argument("--obj-id", required=True, type=_non_negative_int, help="object id")
    predict.add_argument("--out", required=True, help="results CSV to write")
    predict.add_argument(
        "--scenes", type=parse_scenes, help="comma-separated scene ids (default: all)"
    )
    predict.add_argument(
        "--mask",
        choices=("predicted", "gt"),
        default="predicted",
        help="object mask: the mask head's (default) or the dataset's mask_visib",
    )
    predict.add_argument("--depth", action="store_true", help="refine with the depth images")
    predict.set_defaults(handler=_predict)

    evaluate = commands.add_parser("evaluate", help="ADD(-S), MSSD, MSPD recalls of a results CSV")
    evaluate.add_argument("--dataset", required=True, help="BOP dataset folder (with models/)")
    evaluate.add_argument("--split", default="test", help="split folder (default test)")
    evaluate.add_argument("--results", required=True, help="BOP results CSV")
    evaluate.set_defaults(handler=_evaluate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Args:
        argv: The arguments after the program name (``sys.argv[1:]`` if None).

    Returns:
        The exit code: 0 on success, 2 for bad arguments or bad input (one line on stderr),
        130 when interrupted.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # --help (0) or a usage error (2, already printed)
        return stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 2)
    try:
        return args.handler(args)
    except FileProblem as problem:  # BopError and CheckpointError too: one line by design
        print(f"error: {problem}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


# --------------------------------------------------------------------------------------------
# Checks of folders and files


def _writable_folder(path: Path) -> None:
    """Raise FileProblem unless ``path`` is a folder we may create files in."""
    if not path.is_dir():
        raise FileProblem(path, "missing folder" if not path.exists() else "not a folder")
    if not os.access(path, os.W_OK | os.X_OK):
        raise FileProblem(path, "folder is not writable")


def _is_run_file(name: str) -> bool:
    """Whether ``name`` is a file `fit` writes into a run folder (or its temporary file)."""
    return name in RUN_FILES or _TEMPORARY.match(name) is not None


def _check_run_target(out: Path) -> None:
    """Check that `fit` may write a run to ``out``: a new or empty folder, or one holding only
    run files (an earlier run, or what an interrupted fit left), with a writable ancestor."""
    if out.exists():
        if not out.is_dir():
            raise FileProblem(out, "exists and is not a folder")
        foreign = sorted(entry.name for entry in os.scandir(out) if not _is_run_file(entry.name))
        if foreign:
            raise FileProblem(
                out,
                f"not empty and not a run folder (it holds {foreign[0]!r}); "
                "choose a new --out or an earlier run's folder",
            )
        _writable_folder(out)
        return
    ancestor = out.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    _writable_folder(ancestor)


def _check_results_target(out: Path) -> None:
    """Check that a results file can be written to ``out`` (its folder exists, is writable)."""
    if out.is_dir():
        raise FileProblem(out, "is a folder; --out names the results CSV file")
    _writable_folder(out.absolute().parent)


def read_run(run: str | os.PathLike[str]) -> dict:
    """Read and check the ``run.json`` of a run folder.

    Args:
        run: The run folder written by ``fit``.

    Returns:
        The run's description: ``obj_id``, ``profile`` (whose inference settings `predict`
        uses), ``seed``, ``dataset``, ``stage2_crop_size``, ``created`` and more.

    Raises:
        FileProblem: If ``run`` is not a folder, has no ``run.json`` (not a run: ``fit`` writes
            it last), or its ``run.json`` is malformed.
    """
    run = Path(run)
    if not run.is_dir():
        raise FileProblem(run, "missing folder" if not run.exists() else "not a folder")
    path = run / _RUN_JSON
    if not path.exists():
        raise FileProblem(
            run, f"not a run folder (no {_RUN_JSON}; fit writes it last, when a run is complete)"
        )
    info = bop_fields.mapping(path, read_json(path), "the file")
    if info.get("format") != RUN_FORMAT:
        raise FileProblem(path, f"format must be {RUN_FORMAT!r}, got {info.get('format')!r}")
    for key in ("obj_id", "seed", "stage2_crop_size"):
        bop_fields.integer(path, bop_fields.entry(path, info, key, "the file"), key)
    if bop_fields.entry(path, info, "profile", "the file") not in PROFILES:
        raise FileProblem(path, f"profile must be one of {PROFILES}, got {info['profile']!r}")
    return info


def _load_run(run: Path, info: dict) -> tuple[Stage2Model, FeatureCloud]:
    """Load the models and the feature cloud of a run (features from the feature field)."""
    stage1 = load_stage1(run / _STAGE1)
    model = load_stage2(run / _STAGE2, stage1=stage1)  # the run's own stage 1: folders can move
    if model.config.crop_size != info["stage2_crop_size"]:
        raise FileProblem(
            run / _STAGE2,
            f"crop size {model.config.crop_size} differs from stage2_crop_size "
            f"{info['stage2_crop_size']} of {_RUN_JSON}",
        )
    path = run / _CLOUD
    payload = load_checkpoint(path)
    points = payload.get("points")
    if (
        payload.get("kind") != "cloud"
        or not isinstance(points, torch.Tensor)
        or points.ndim != 2
        or points.shape[1] != 3
        or points.shape[0] < 4
        or not torch.isfinite(points).all()
    ):
        raise CheckpointError(path, "not a feature-cloud checkpoint (kind 'cloud', points (M, 3))")
    points = points.float()
    with torch.no_grad():
        features = model.feature_field(points)
    return model, FeatureCloud(points, features)


# --------------------------------------------------------------------------------------------
# fit


def _fit(args: argparse.Namespace) -> int:
    """``fit``: stage 1, surfaces, stage 2 and feature cloud; writes the run folder."""
    start = time.perf_counter()
    config = preset(args.profile)
    seed = config.seed if args.seed is None else args.seed
    out = Path(args.out)
    _check_run_target(out)
    # Cheap checks first (JSON, file existence, obj_id present), then every image is decoded by
    # load_views before any training starts.
    BopDataset(args.dataset, "train").frames(obj_id=args.obj_id)
    if args.device == "cuda":
        print("note: the models run on the CPU in this version; --device cuda changes nothing")
    seconds: dict[str, float] = {}
    clock = time.perf_counter()
    views1 = load_views(args.dataset, args.obj_id, config.stage1.crop_size, segment=True)
    views2 = load_views(args.dataset, args.obj_id, config.stage2.crop_size, segment=False)
    seconds["load"], clock = time.perf_counter() - clock, time.perf_counter()
    stage1 = fit_stage1(views1, config.stage1, seed=seed)
    seconds["stage1"], clock = time.perf_counter() - clock, time.perf_counter()
    surfaces = surface_maps(stage1, views2, config.stage2.surface_samples)
    seconds["surfaces"], clock = time.perf_counter() - clock, time.perf_counter()
    model = fit_stage2(stage1, views2, config.stage2, seed=seed, surfaces=surfaces)
    cloud = feature_cloud(model, surfaces, spacing=config.inference.cloud_spacing)
    seconds["stage2"], clock = time.perf_counter() - clock, time.perf_counter()

    out.mkdir(parents=True, exist_ok=True)
    (out / _RUN_JSON).unlink(missing_ok=True)  # no run until the new run.json is in place
    save_stage1(stage1, out / _STAGE1)
    save_stage2(model, out / _STAGE2, out / _STAGE1)
    save_checkpoint(out / _CLOUD, {"kind": "cloud", "points": cloud.points})
    seconds["save"] = time.perf_counter() - clock
    seconds["total"] = time.perf_counter() - start
    info = {
        "format": RUN_FORMAT,
        "obj_id": args.obj_id,
        "profile": config.profile,
        "seed": seed,
        "dataset": str(Path(args.dataset).resolve()),
        "stage2_crop_size": config.stage2.crop_size,
        "cloud_spacing": config.inference.cloud_spacing,
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "device": args.device,
        "train_views": len(views1),
        "cloud_points": int(cloud.points.shape[0]),
        "seconds": {name: round(value, 3) for name, value in seconds.items()},
    }
    with atomic_write(out / _RUN_JSON) as file:
        file.write(json.dumps(info, indent=2) + "\n")
    summary = (
        f"Fitted obj_id {args.obj_id} of {args.dataset} on {len(views1)} training views "
        f"(profile {config.profile}, seed {seed}) in {seconds['total']:.1f} s: loading "
        f"{seconds['load']:.1f} s, stage 1 {seconds['stage1']:.1f} s "
        f"({len(stage1.history)} steps, training PSNR {stage1.history[-1]['psnr']:.1f} dB), "
        f"surface points {seconds['surfaces']:.1f} s, stage 2 {seconds['stage2']:.1f} s "
        f"({len(model.history)} steps, InfoNCE {model.history[-1]['contrastive']:.3f}), "
        f"feature cloud of {cloud.points.shape[0]} points. Wrote "
        + ", ".join(str(out / name) for name in RUN_FILES)
        + "."
    )
    print(textwrap.fill(summary, width=100, break_long_words=False, break_on_hyphens=False))
    return 0


# --------------------------------------------------------------------------------------------
# predict


def _with_gt_masks(frames: Sequence[BopFrame]) -> list[BopFrame]:
    """The frames with the one ``mask_visib`` file of their image attached, for ``--mask gt``.

    Mask files are named ``{im_id:06d}_{gt_index:06d}.png`` after the instance's index in
    ``scene_gt.json``, which prediction does not read; so each image must have exactly one mask
    file, taken to be the object's. Only file names are listed here; `validate` decodes them.

    Raises:
        BopError: For a missing ``mask_visib`` folder, an image without a mask file, or one with
            several (one object per image is needed).
    """
    listings: dict[Path, dict[int, list[str]]] = {}
    result = []
    for frame in frames:
        folder = frame.rgb_path.parent.parent / "mask_visib"
        if folder not in listings:
            if not folder.is_dir():
                raise BopError(folder, "missing folder (--mask gt reads the visible masks)")
            names: dict[int, list[str]] = defaultdict(list)
            for entry in os.scandir(folder):
                match = _MASK_NAME.match(entry.name)
                if match:
                    names[int(match.group(1))].append(entry.name)
            listings[folder] = names
        found = sorted(listings[folder].get(frame.im_id, []))
        if not found:
            raise BopError(
                folder / f"{frame.im_id:06d}_*.png", "missing file (--mask gt needs one per image)"
            )
        if len(found) > 1:
            raise BopError(
                folder,
                f"image {frame.im_id} has {len(found)} mask files ({', '.join(found)}); "
                "--mask gt needs one object per image, since without scene_gt.json the "
                "object's instance is unknown (use --mask predicted)",
            )
        gt_index = int(_MASK_NAME.match(found[0]).group(2))
        result.append(
            dataclasses.replace(frame, gt_index=gt_index, mask_visib_path=folder / found[0])
        )
    return result


def _predict(args: argparse.Namespace) -> int:
    """``predict``: one pose per image of the split's scenes; writes a BOP results CSV."""
    run, out = Path(args.run), Path(args.out)
    info = read_run(run)
    if info["obj_id"] != args.obj_id:
        raise FileProblem(run, f"trained for obj_id {info['obj_id']}, not {args.obj_id}")
    _check_results_target(out)
    require = ("rgb", "depth") if args.depth else ("rgb",)
    dataset = BopDataset(args.dataset, args.split, read_gt=False)  # never opens scene_gt*.json
    frames = dataset.frames(obj_id=args.obj_id, scene_ids=args.scenes, require=require)
    if not frames:
        raise BopError(dataset.split_dir, "no images in scene_camera.json of the chosen scenes")
    if args.mask == "gt":
        frames = _with_gt_masks(frames)
        require += ("mask_visib",)
    model, cloud = _load_run(run, info)
    validate(frames, require=require)  # decode every file up front: errors come before the work
    # The inference settings of the run's profile (the cloud was thinned with them in fit).
    estimator = PoseEstimator(model, cloud, preset(info["profile"]).inference)
    estimates = []
    for frame in tqdm(frames, desc="predict", unit="image"):
        prediction = estimator.predict(
            load_rgb(frame.rgb_path),
            frame.K,
            mask=load_mask(frame.mask_visib_path) if args.mask == "gt" else None,
            depth_mm=load_depth(frame.depth_path, frame.depth_scale) if args.depth else None,
        )
        if prediction.success:
            estimates.append(
                PoseEstimate(
                    scene_id=frame.scene_id,
                    im_id=frame.im_id,
                    obj_id=args.obj_id,
                    score=prediction.score,
                    R=prediction.pose[:3, :3],
                    t=prediction.pose[:3, 3],
                    time=prediction.seconds["total"],
                )
            )
    write_results_csv(out, estimates)
    print(
        f"{len(estimates)} of {len(frames)} images got a pose (mask {args.mask}"
        f"{', depth' if args.depth else ''}); images without one have no row. Wrote {out}."
    )
    return 0


# --------------------------------------------------------------------------------------------
# evaluate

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


def _table(rows: list[tuple[str, dict]]) -> str:
    """Format ``(name, summarise(...))`` rows as a fixed-width table."""
    lines = [f"{'':<10}" + "".join(f"{title:>13}" for title, _, _ in _COLUMNS)]
    for name, summary in rows:
        cells = "".join(f"{fmt.format(summary[key]):>13}" for _, key, fmt in _COLUMNS)
        lines.append(f"{name:<10}" + cells)
    return "\n".join(lines)


def _evaluate_object(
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


def _evaluate(args: argparse.Namespace) -> int:
    """``evaluate``: recalls of a results CSV against the split's ground truth."""
    results = Path(args.results)
    estimates = read_results_csv(results)
    dataset = BopDataset(args.dataset, args.split)
    if not estimates:
        print(f"{results} holds no estimates: nothing to evaluate (it names no object).")
        return 0
    scenes = sorted({e.scene_id for e in estimates})
    obj_ids = sorted({e.obj_id for e in estimates})
    infos = load_models_info(args.dataset)
    missing = [obj_id for obj_id in obj_ids if obj_id not in infos]
    if missing:
        raise BopError(
            Path(args.dataset) / "models" / "models_info.json",
            f"no entry for obj_id {missing[0]} (named in {results})",
        )
    # Read every input before computing anything.
    gt = {obj_id: dataset.frames(obj_id, scenes, require=()) for obj_id in obj_ids}
    points = {obj_id: load_model_points(args.dataset, obj_id) for obj_id in obj_ids}
    widths = {obj_id: load_rgb(gt[obj_id][0].rgb_path).shape[1] for obj_id in obj_ids}

    print(
        f"{results}: {len(estimates)} estimates of obj_id {', '.join(map(str, obj_ids))} "
        f"in scenes {', '.join(map(str, scenes))} of {dataset.split_dir}"
    )
    for obj_id in obj_ids:
        rows, note = _evaluate_object(
            [e for e in estimates if e.obj_id == obj_id],
            gt[obj_id],
            infos[obj_id],
            points[obj_id],
            widths[obj_id],
        )
        print(f"\nobj_id {obj_id}: {note}")
        print(_table(rows))
    print(
        "\nA missing estimate counts as wrong. AR is the mean of AR_MSSD and AR_MSPD: VSD is not\n"
        "computed, so AR is not comparable with published BOP scores."
    )
    return 0
