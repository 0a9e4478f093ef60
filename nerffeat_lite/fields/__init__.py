"""Fields: callables mapping 3D points (and view directions) to density, colour and features."""

from nerffeat_lite.fields.analytic import ConstantBox, SoftSphere
from nerffeat_lite.fields.base import FieldOutput, RadianceField
from nerffeat_lite.fields.encoding import HarmonicEncoding
from nerffeat_lite.fields.grid import GridField, cube_lattice, density_shift_for_silhouette
from nerffeat_lite.fields.masked import OccupancyMaskedField
from nerffeat_lite.fields.nerf_mlp import NerfMLPField

__all__ = [
    "ConstantBox",
    "FieldOutput",
    "GridField",
    "HarmonicEncoding",
    "NerfMLPField",
    "OccupancyMaskedField",
    "RadianceField",
    "SoftSphere",
    "cube_lattice",
    "density_shift_for_silhouette",
]
