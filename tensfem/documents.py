"""The documents tensfem reads and writes: TOML scenes and the JSON summaries, rows and checkpoints' headers.

A document's values have no static type: a TOML table or a JSON object holds strings, numbers, booleans, lists and
tables, and on their way into JSON also numpy scalars and arrays (``formats.files.write_json`` converts them).
These two names are where the code says so; everything else in tensfem is typed, and ``typing.Any`` appears only
here and in the scene package, which reads the TOML (tests/test_architecture.py checks).
"""

from __future__ import annotations

from typing import Any, TypeAlias

__all__ = ["Document", "Value"]

#: one value of a TOML or JSON document
Value: TypeAlias = Any
#: a TOML table or JSON object: names to values
Document: TypeAlias = dict[str, Value]
