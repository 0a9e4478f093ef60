"""Fields: callables mapping 3D points (and view directions) to density, colour and features."""

from nerffeat_lite.fields.analytic import ConstantBox, SoftSphere
from nerffeat_lite.fields.base import FieldOutput, RadianceField

__all__ = ["ConstantBox", "FieldOutput", "RadianceField", "SoftSphere"]
