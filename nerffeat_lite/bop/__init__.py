"""Reading and writing BOP datasets and results (https://bop.felk.cvut.cz), with checked inputs.

- :class:`BopDataset` lists the frames of a split; :func:`validate` decodes their images up front.
- :func:`load_rgb`, :func:`load_mask`, :func:`load_depth` load one image each.
- :func:`load_models_info`, :func:`load_model_points` read ``models/``: evaluation only.
- :func:`write_results_csv`, :func:`read_results_csv` handle BOP results files.

Every problem with an input file raises :class:`BopError`, whose message is one line
``"<path>: <problem>"``.
"""

from .errors import BopError
from .images import load_depth, load_mask, load_rgb
from .models import ModelInfo, load_model_points, load_models_info
from .reader import KINDS, BopDataset, BopFrame
from .results import HEADER, PoseEstimate, read_results_csv, write_results_csv
from .validation import validate

__all__ = [
    "HEADER",
    "KINDS",
    "BopDataset",
    "BopError",
    "BopFrame",
    "ModelInfo",
    "PoseEstimate",
    "load_depth",
    "load_mask",
    "load_model_points",
    "load_models_info",
    "load_rgb",
    "read_results_csv",
    "validate",
    "write_results_csv",
]
