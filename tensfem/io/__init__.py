"""Outputs: atomic files, CSV tables, JSON summaries, Markdown reports, plots (matplotlib imported lazily)."""

from .files import atomic_path, write_csv, write_json, write_text

__all__ = ["atomic_path", "write_csv", "write_json", "write_text"]
