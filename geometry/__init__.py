"""Geometry every layer shares; it imports nothing of the project."""

from geometry.camera import Pinhole

__all__ = ["Pinhole"]
