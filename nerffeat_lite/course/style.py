"""One figure style for the whole series: a colour-blind-safe palette, readable text, no overlaps.

The palette is Okabe and Ito's eight colours (distinguishable with the common colour-vision
deficiencies); sequential images use ``viridis``, signed ones ``PuOr``.
"""

from __future__ import annotations

import matplotlib as mpl
from cycler import cycler

__all__ = ["DIVERGING_CMAP", "PALETTE", "SEQUENTIAL_CMAP", "legend_outside", "use_series_style"]

PALETTE: dict[str, str] = {
    "blue": "#0072B2",
    "orange": "#E69F00",
    "green": "#009E73",
    "vermillion": "#D55E00",
    "sky": "#56B4E9",
    "purple": "#CC79A7",
    "yellow": "#F0E442",
    "black": "#000000",
}
"""Okabe-Ito colours by name; the line cycle uses them in this order."""

SEQUENTIAL_CMAP = "viridis"
DIVERGING_CMAP = "PuOr"


def use_series_style() -> None:
    """Set matplotlib's defaults for the series: palette, font sizes, layout without overlaps."""
    mpl.rcParams.update(
        {
            "axes.prop_cycle": cycler(color=list(PALETTE.values())),
            "image.cmap": SEQUENTIAL_CMAP,
            "figure.dpi": 100,
            "savefig.dpi": 100,
            "figure.constrained_layout.use": True,
            "font.size": 10,
            "axes.titlesize": 10,
            "axes.labelsize": 10,
            "xtick.labelsize": 9,
            "ytick.labelsize": 9,
            "legend.fontsize": 9,
            "legend.framealpha": 0.9,
            "axes.spines.top": False,
            "axes.spines.right": False,
        }
    )


def legend_outside(ax, title: str | None = None) -> None:
    """Place the legend of ``ax`` to the right of the axes, where it cannot cover data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, title=title)
