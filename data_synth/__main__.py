"""Command line: ``python -m data_synth --out DIR [--objects ...] [--seed N] [--size WxH] ...``.

Bad arguments, an existing output folder or a view that cannot be framed print one line on stderr
and exit with code 2, without a traceback.
"""

import argparse
import sys
import time
from collections.abc import Sequence

from data_synth.config import SynthConfig
from data_synth.generate import generate_dataset
from data_synth.objects import OBJECT_NAMES

_DEFAULTS = SynthConfig()


class _OneLineParser(argparse.ArgumentParser):
    """Argument parser whose errors are a single line on stderr (exit code 2)."""

    def error(self, message: str) -> None:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(part.isdigit() for part in parts):
        raise argparse.ArgumentTypeError(f"size must look like 160x120, got {text!r}")
    return int(parts[0]), int(parts[1])


def _parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="python -m data_synth", description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="dataset folder to create")
    parser.add_argument(
        "--objects", nargs="+", choices=OBJECT_NAMES, default=list(_DEFAULTS.objects)
    )
    parser.add_argument("--seed", type=int, default=_DEFAULTS.seed)
    parser.add_argument(
        "--size", type=_size, default=(_DEFAULTS.width, _DEFAULTS.height), metavar="WxH"
    )
    parser.add_argument("--train-views", type=int, default=_DEFAULTS.train_views)
    parser.add_argument("--test-views", type=int, default=_DEFAULTS.test_views)
    parser.add_argument(
        "--occluded-test-views",
        type=int,
        help="occluded views among the last test views (default: a third of --test-views)",
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="replace OUT if it is an earlier dataset"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        config = SynthConfig(
            objects=tuple(args.objects),
            train_views=args.train_views,
            test_views=args.test_views,
            occluded_test_views=(
                args.test_views // 3
                if args.occluded_test_views is None
                else args.occluded_test_views
            ),
            width=args.size[0],
            height=args.size[1],
            seed=args.seed,
        )
    except ValueError as error:
        parser.error(str(error))
    start = time.perf_counter()
    try:
        out = generate_dataset(
            args.out, config, progress=not args.no_progress, overwrite=args.overwrite
        )
    except (FileExistsError, RuntimeError) as error:
        parser.error(str(error))
    print(f"wrote {out} in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
