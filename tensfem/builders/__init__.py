"""Builders: one module per structure family. Each returns a :class:`~tensfem.Structure` plus what
post-processing needs (node groups)."""

from .prism import Prism, prism
from .two_string import TwoString, two_string

__all__ = ["Prism", "TwoString", "prism", "two_string"]
