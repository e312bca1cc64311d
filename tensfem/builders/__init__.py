"""Builders: one module per structure family. Each returns a :class:`~tensfem.Structure` plus what
post-processing needs (node groups)."""

from .prism import Prism, prism
from .two_string import TwoString, two_string
from .von_mises import VonMises, von_mises

__all__ = ["Prism", "TwoString", "VonMises", "prism", "two_string", "von_mises"]
