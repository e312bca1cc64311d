"""Small variants of the shipped scenes for tests: textual edits of a scenes/*.toml file."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SMALL_STRIP = {"cols = 50": "cols = 10", "part2_start = 18": "part2_start = 4",
               "snapshots = [0.02, 0.073, 0.15, 0.22, 0.29]": "plots = false"}


def edited_scene(tmp_path: Path, name: str, edits: dict[str, str]) -> Path:
    text = (ROOT / "scenes" / f"{name}.toml").read_text()
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new)
    out = tmp_path / f"{name}_edited.toml"
    out.write_text(text)
    return out
