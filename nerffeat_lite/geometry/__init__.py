"""Geometry: pinhole cameras, square crops, weak-label poses, the bounding volume, meshes."""
