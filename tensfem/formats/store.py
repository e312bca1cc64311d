"""Where runs are written: a local folder or any fsspec URL (``file://``, ``memory://``, ``s3://``, ``gs://``, …).

A :class:`Store` writes each file atomically (a hidden temporary name beside it, then a move), as the local
writers of :mod:`.files` do, so a reader never sees a half-written file. Runs are made in a local scratch folder
and copied into the store file by file (:meth:`Store.put_folder`).
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path

from ..documents import Value

__all__ = ["Store"]


class Store:
    """A folder addressed by a local path or an fsspec URL."""

    def __init__(self, url: str | Path) -> None:
        import fsspec

        self.url = str(url)
        self.fs, self.root = fsspec.core.url_to_fs(self.url)
        self.fs.makedirs(self.root, exist_ok=True)

    @property
    def local(self) -> Path | None:
        """The local folder behind the store, or None for a remote or in-memory one."""
        protocol = self.fs.protocol if isinstance(self.fs.protocol, str) else self.fs.protocol[0]
        return Path(self.root) if protocol in ("file", "local") else None

    def _path(self, rel: str) -> str:
        return f"{self.root.rstrip('/')}/{rel.lstrip('/')}" if rel else self.root

    def exists(self, rel: str) -> bool:
        return bool(self.fs.exists(self._path(rel)))

    def read_text(self, rel: str) -> str | None:
        """The file's text, or None when it is missing."""
        try:
            return str(self.fs.cat_file(self._path(rel)).decode("utf-8"))
        except FileNotFoundError:
            return None

    def read_json(self, rel: str) -> Value:
        text = self.read_text(rel)
        return None if text is None else json.loads(text)

    def write_bytes(self, rel: str, data: bytes) -> None:
        """Write ``data`` to ``rel`` atomically (temporary name in the same folder, then a move)."""
        final = self._path(rel)
        parent, _, name = final.rpartition("/")
        self.fs.makedirs(parent, exist_ok=True)
        tmp = f"{parent}/.{name}.{uuid.uuid4().hex[:8]}.tmp"
        self.fs.pipe_file(tmp, data)
        self.fs.mv(tmp, final)

    def put_folder(self, local: Path, rel: str = "") -> list[str]:
        """Copy every file under ``local`` to ``rel`` in the store, each atomically; returns the names copied."""
        names = []
        for f in sorted(p for p in local.rglob("*") if p.is_file()):
            name = f.relative_to(local).as_posix()
            self.write_bytes(f"{rel}/{name}" if rel else name, f.read_bytes())
            names.append(name)
        return names

    def folders(self) -> list[str]:
        """The names of the folders at the top of the store."""
        try:
            entries = self.fs.ls(self.root, detail=True)
        except FileNotFoundError:
            return []
        return sorted(e["name"].rstrip("/").rpartition("/")[2] for e in entries if e["type"] == "directory")
