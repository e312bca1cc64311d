"""Builders: one module per structure family. Each returns a :class:`~tensfem.Structure` plus what
post-processing needs (node groups)."""

from .chain import Chain, chain, prism_law
from .prism import Prism, prism
from .two_string import TwoString, two_string
from .von_mises import VonMises, von_mises

__all__ = ["Chain", "Prism", "TwoString", "VonMises", "chain", "prism", "prism_law", "two_string", "von_mises"]
