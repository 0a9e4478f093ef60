"""Command line: fit a run on a BOP train split, predict poses on a split, evaluate the results.

Usage (``nerffeat-lite`` or ``python -m nerffeat_lite``)::

    nerffeat-lite fit --dataset DIR --obj-id ID --out RUN [--profile quick|full]
        [--seed N] [--device cpu|cuda]
    nerffeat-lite predict --run RUN --dataset DIR --split test --obj-id ID
        --out results.csv [--scenes 1,2] [--mask predicted|gt] [--depth]
    nerffeat-lite evaluate --dataset DIR --split test --results results.csv

What each command reads is the method's contract (weak labels, no CAD model):

- ``fit`` reads the train split only: rgb, mask_visib, ``scene_camera.json`` and
  ``scene_gt.json`` (for the poses relative to the first view). Never ``models/``.
- ``predict`` reads rgb and ``scene_camera.json`` of every image of the chosen scenes, plus depth
  with ``--depth`` and mask_visib with ``--mask gt``. Never ``scene_gt*.json`` nor ``models/``.
- ``evaluate`` reads ``scene_gt.json`` (``scene_gt_info.json`` if present), ``models/`` and the
  results file.

Each command is a thin layer over the Python API (`nerffeat_lite.pipeline`): ``fit`` is
`nerffeat_lite.fit` then `Run.save` (the run folder of `nerffeat_lite.run_folder`), ``predict``
is `nerffeat_lite.load_run` then `Run.predict_frames`, ``evaluate`` is
`nerffeat_lite.evaluation.results.score_results`.

Bad input (a missing or malformed file, an unknown obj_id, a folder that is not a run, bad
arguments) prints one line ``error: <path>: <problem>`` on stderr and exits with code 2, before
any long work and without writing output. Other exceptions are bugs and keep their traceback.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path

import torch

from nerffeat_lite.atomic import check_writable_folder
from nerffeat_lite.bop import write_results_csv
from nerffeat_lite.config import PROFILES, preset
from nerffeat_lite.errors import FileProblem
from nerffeat_lite.evaluation.results import format_table, score_results
from nerffeat_lite.pipeline import fit, load_run
from nerffeat_lite.run_folder import RUN_FILES, check_run_target

__all__ = ["build_parser", "main", "parse_scenes"]

PROG = "nerffeat-lite"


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
# The commands


def _fit(args: argparse.Namespace) -> int:
    """``fit``: stage 1, surfaces, stage 2 and feature cloud; writes the run folder."""
    config = preset(args.profile)
    seed = config.seed if args.seed is None else args.seed
    out = Path(args.out)
    check_run_target(out)
    if args.device == "cuda":
        print("note: the models run on the CPU in this version; --device cuda changes nothing")
    run = fit(args.dataset, args.obj_id, config=config, seed=seed)
    run.save(out)
    seconds, model = run.info["seconds"], run.model
    variant = f", stage 2 {config.stage2_variant}" if config.stage2_variant else ""
    summary = (
        f"Fitted obj_id {args.obj_id} of {args.dataset} on {run.info['train_views']} training "
        f"views (profile {config.profile}{variant}, seed {seed}) in {seconds['total']:.1f} s: "
        f"loading {seconds['load']:.1f} s, stage 1 {seconds['stage1']:.1f} s "
        f"({len(model.stage1.history)} steps, training PSNR "
        f"{model.stage1.history[-1]['psnr']:.1f} dB), surface points "
        f"{seconds['surfaces']:.1f} s, stage 2 {seconds['stage2']:.1f} s "
        f"({len(model.history)} steps, InfoNCE {model.history[-1]['contrastive']:.3f}), "
        f"feature cloud of {run.info['cloud_points']} points. Wrote "
        + ", ".join(str(out / name) for name in RUN_FILES)
        + "."
    )
    print(textwrap.fill(summary, width=100, break_long_words=False, break_on_hyphens=False))
    return 0


def _check_results_target(out: Path) -> None:
    """Check that a results file can be written to ``out`` (its folder exists, is writable)."""
    if out.is_dir():
        raise FileProblem(out, "is a folder; --out names the results CSV file")
    check_writable_folder(out.absolute().parent)


def _predict(args: argparse.Namespace) -> int:
    """``predict``: one pose per image of the split's scenes; writes a BOP results CSV."""
    run, out = load_run(args.run), Path(args.out)
    if run.obj_id != args.obj_id:
        raise FileProblem(args.run, f"trained for obj_id {run.obj_id}, not {args.obj_id}")
    _check_results_target(out)
    frames = run.split_frames(args.dataset, args.split, args.scenes, args.mask, args.depth)
    estimates = list(run.predict_frames(frames, args.mask, args.depth))
    write_results_csv(out, estimates)
    print(
        f"{len(estimates)} of {len(frames)} images got a pose (mask {args.mask}"
        f"{', depth' if args.depth else ''}); images without one have no row. Wrote {out}."
    )
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    """``evaluate``: recalls of a results CSV against the split's ground truth."""
    results = Path(args.results)
    estimates, scenes, scores = score_results(args.dataset, args.split, results)
    if not estimates:
        print(f"{results} holds no estimates: nothing to evaluate (it names no object).")
        return 0
    split_dir = Path(args.dataset) / args.split
    print(
        f"{results}: {len(estimates)} estimates of obj_id "
        f"{', '.join(str(s.obj_id) for s in scores)} in scenes {', '.join(map(str, scenes))} "
        f"of {split_dir}"
    )
    for object_scores in scores:
        print(f"\nobj_id {object_scores.obj_id}: {object_scores.note}")
        print(format_table(object_scores.rows))
    print(
        "\nA missing estimate counts as wrong. AR is the mean of AR_MSSD and AR_MSPD: VSD is not\n"
        "computed, so AR is not comparable with published BOP scores."
    )
    return 0
