"""Execute the notebook series headless: executed notebooks, figures and a metrics summary.

Usage::

    python -m nerffeat_lite.experiments.series --out outputs [--profile full|quick] [--only 00 01]
    [--in-place]

Writes ``OUT/notebooks/*.ipynb`` (executed), ``OUT/figures/<notebook>/cellNN_K.png`` (every
figure), ``OUT/metrics/<notebook>.json`` (recorded by the notebooks) and ``OUT/metrics.json``
plus ``OUT/summary.md``. ``--in-place`` also writes the executed notebooks back into
``notebooks/``: that is how the committed outputs are refreshed (use the full profile).
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import re
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError
from tqdm.auto import tqdm

from nerffeat_lite.config import PROFILE_ENV, PROFILES, preset
from nerffeat_lite.experiments.report import OUTPUT_ENV

__all__ = ["execute_notebook", "main", "series_notebooks"]

NOTEBOOK_DIR = Path(__file__).resolve().parents[2] / "notebooks"
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def series_notebooks(folder: Path = NOTEBOOK_DIR, only: list[str] | None = None) -> list[Path]:
    """The notebooks ``NN_name.ipynb`` in order, optionally only those with the given prefixes."""
    paths = sorted(folder.glob("[0-9][0-9]_*.ipynb"))
    if only:
        paths = [p for p in paths if any(p.name.startswith(prefix) for prefix in only)]
    return paths


def _save_figures(notebook, folder: Path) -> int:
    count = 0
    for index, cell in enumerate(notebook.cells):
        for k, output in enumerate(cell.get("outputs", [])):
            png = output.get("data", {}).get("image/png")
            if png:
                folder.mkdir(parents=True, exist_ok=True)
                (folder / f"cell{index:02d}_{k}.png").write_bytes(base64.b64decode(png))
                count += 1
    return count


def _drop_timing_metadata(notebook) -> None:
    for cell in notebook.cells:
        cell.metadata.pop("execution", None)


def execute_notebook(path: Path, timeout: int = 3600):
    """Execute one notebook in its own folder with a fresh kernel.

    Args:
        path: the notebook.
        timeout: seconds allowed per cell: a safety net for a hung kernel, above the longest
            cell (notebook 06's full profile trains its rows in one cell: over 30 min on 2 cores
            from empty caches).

    Returns:
        The executed notebook (``nbformat.NotebookNode``); raises ``CellExecutionError``.
    """
    notebook = nbformat.read(path, as_version=4)
    cells = [c for c in notebook.cells if c.cell_type == "code"]
    with tqdm(total=len(cells), desc=path.stem, unit="cell", leave=False) as bar:
        client = NotebookClient(
            notebook,
            timeout=timeout,
            kernel_name="python3",
            resources={"metadata": {"path": str(path.parent)}},
            on_cell_executed=lambda **_: bar.update(1),
        )
        client.execute()
    _drop_timing_metadata(notebook)
    return notebook


def _summary_table(metrics: dict[str, dict[str, float]], seconds: dict[str, float]) -> str:
    lines = ["| notebook | time (s) | metric | value |", "|---|---|---|---|"]
    for name, elapsed in seconds.items():
        rows = metrics.get(name) or {"(none recorded)": float("nan")}
        for i, (key, value) in enumerate(sorted(rows.items())):
            lines.append(
                f"| {name if i == 0 else ''} | {f'{elapsed:.1f}' if i == 0 else ''} "
                f"| {key} | {value:.4g} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog="python -m nerffeat_lite.experiments.series",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--profile", choices=PROFILES, default="full")
    parser.add_argument("--only", nargs="*", help="notebook prefixes to run, e.g. 00 01")
    parser.add_argument("--notebooks", type=Path, default=NOTEBOOK_DIR, help="series folder")
    parser.add_argument(
        "--in-place", action="store_true", help="also write executed notebooks back into notebooks/"
    )
    args = parser.parse_args(argv)

    paths = series_notebooks(args.notebooks, only=args.only)
    if not paths:
        print(f"error: no notebooks matched in {args.notebooks}", file=sys.stderr)
        return 2
    out = args.out.resolve()
    (out / "notebooks").mkdir(parents=True, exist_ok=True)
    os.environ[PROFILE_ENV] = args.profile
    os.environ[OUTPUT_ENV] = str(out)
    variant = preset(args.profile).stage2_variant
    print(f"profile {args.profile}" + (f", stage 2 {variant}" if variant else ""), file=sys.stderr)

    seconds: dict[str, float] = {}
    failed: list[str] = []
    for path in tqdm(paths, desc=f"series ({args.profile})", unit="notebook"):
        start = time.perf_counter()
        try:
            notebook = execute_notebook(path)
        except CellExecutionError as error:
            failed.append(path.stem)
            last_line = _ANSI.sub("", str(error)).strip().splitlines()[-1]
            print(f"{path}: a cell failed: {last_line}", file=sys.stderr)
            continue
        finally:
            seconds[path.stem] = time.perf_counter() - start
        nbformat.write(notebook, out / "notebooks" / path.name)
        _save_figures(notebook, out / "figures" / path.stem)
        if args.in_place:
            nbformat.write(notebook, path)

    metrics = {p.stem: json.loads(p.read_text()) for p in sorted((out / "metrics").glob("*.json"))}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True))
    table = _summary_table(metrics, seconds)
    (out / "summary.md").write_text(f"# Series run, profile {args.profile}\n\n{table}\n")
    print(table)
    print(f"wrote {out}")
    if failed:
        print(f"error: {len(failed)} notebook(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
