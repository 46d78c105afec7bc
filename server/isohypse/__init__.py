"""Isohypse: elevation and bathymetry meshes as 3D Tiles, drawn like a topographic map."""

__version__ = "0.1.0"
