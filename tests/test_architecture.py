"""The shape rules the code keeps: no function or method above cyclomatic complexity 15, layers that import downwards
only (import-linter), ``typing.Any`` only at the document boundary, and docs that name every scene key."""

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _blocks(block):
    """A radon block and every method, closure and inner class inside it (a class's own score is not a function's)."""
    if type(block).__name__ != "Class":
        yield block
    for part in ("methods", "closures", "inner_classes"):
        for inner in getattr(block, part, ()):
            yield from _blocks(inner)


def test_no_function_or_method_above_complexity_15():
    radon = pytest.importorskip("radon.complexity")
    worst = []
    for path in sorted((ROOT / "tensfem").rglob("*.py")):
        for top in radon.cc_visit(path.read_text(encoding="utf-8")):
            for block in _blocks(top):
                if block.complexity > 15:
                    worst.append(f"{path.relative_to(ROOT)}:{block.lineno} {block.name} ({block.complexity})")
    assert not worst, worst


#: where ``typing.Any`` may appear: the scene package (it reads the TOML) and the module naming a document's values
ANY_ALLOWED = ("tensfem/scene/", "tensfem/documents.py")


def _uses_of_any(source: str) -> list[int]:
    """The lines where ``Any`` is named: as a name, as ``typing.Any``, or inside a string annotation."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Name) and node.id == "Any":
            lines.append(node.lineno)
        elif isinstance(node, ast.Attribute) and node.attr == "Any":
            lines.append(node.lineno)
        elif isinstance(node, ast.alias) and node.name == "Any":
            lines.append(node.lineno)
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str) and len(node.value) < 200
              and re.search(r"(\[|^|, |\| )Any(\]|$|,| \|)", node.value)):  # a string annotation
            lines.append(node.lineno)
    return sorted(lines)


def test_any_only_at_the_document_boundary():
    found = []
    for path in sorted((ROOT / "tensfem").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(ANY_ALLOWED):
            continue
        found += [f"{rel}:{line}" for line in _uses_of_any(path.read_text(encoding="utf-8"))]
    assert not found, found


def test_the_any_search_finds_each_spelling():
    """The rule above would pass vacuously if the search missed a spelling."""
    src = ("from typing import Any\nimport typing\nx: Any = 1\ny: typing.Any = 2\n"
           "def f(a: 'dict[str, Any]') -> None: ...\nz = 'Anything goes'\n")
    assert _uses_of_any(src) == [1, 3, 4, 5]


def test_the_complexity_walk_sees_methods_and_closures():
    """The rule above would pass vacuously if the walk missed methods or nested functions."""
    radon = pytest.importorskip("radon.complexity")
    branches = "\n".join(f"        if x == {i}:\n            x += 1" for i in range(16))
    src = f"class A:\n    def m(self, x):\n{branches}\n        return x\n"
    src += "def outer():\n    def inner(x):\n" + branches + "\n        return x\n    return inner\n"
    found = {b.name: b.complexity for top in radon.cc_visit(src) for b in _blocks(top)}
    assert found["m"] > 15 and found["inner"] > 15, found


def test_no_import_cycle_anywhere_in_tensfem():
    """No module imports one that imports it back, directly or through others (annotation-only imports under
    TYPE_CHECKING never run and are left out): Tarjan's strongly connected components of grimp's import graph,
    each a single module. A package's __init__ re-exporting its own modules is the one allowed back edge."""
    grimp = pytest.importorskip("grimp")
    graph = grimp.build_graph("tensfem", exclude_type_checking_imports=True, cache_dir=None)
    mods = sorted(graph.modules)

    def edges(m):
        for n in graph.find_modules_directly_imported_by(m):
            if not (m.startswith(n + ".") or n.startswith(m + ".")):  # package <-> its own submodule
                yield n

    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):  # recursive Tarjan: the graph has < 200 modules
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges(v):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for m in mods:
        if m not in index:
            visit(m)
    assert not cycles, cycles


def test_layers_import_downwards_only():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    if not Path(exe).exists():
        pytest.skip("import-linter not installed")
    out = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout[-3000:]
    assert "broken" not in out.stdout.split("Contracts:")[-1].replace("0 broken", "")


def test_scene_reference_names_every_key():
    from tensfem.scene import model as S
    from tensfem.scene.kinds import analysis_kinds
    from tensfem.scene.registry import BUILDERS, LAW_SPECS

    doc = (ROOT / "docs" / "scenes.md").read_text(encoding="utf-8")
    specs = [v for k, v in vars(S).items() if k.endswith("_SCHEMA")]
    specs += [b.params for b in BUILDERS.values()] + [law.params for law in LAW_SPECS.values()]
    kinds = analysis_kinds()
    specs += [k.output for k in kinds.values()] + [sec.spec for k in kinds.values() for sec in k.sections.values()]
    assert all(f'"{name}"' in doc for name in kinds), "every kind of analysis is in docs/scenes.md"
    assert all(f"`[{n}]`" in doc or f"`[[{n}]]`" in doc for k in kinds.values() for n in k.sections)
    missing = sorted({key for spec in specs for key in spec if f"`{key}`" not in doc})
    assert not missing, missing
    assert all(f"`{name}`" in doc for name in [*BUILDERS, *LAW_SPECS])


def test_the_limits_in_the_scene_reference_are_the_codes():
    """docs/scenes.md's "Limits checked before any work" gives the limits' values: they are the constants'."""
    from tensfem.scene.model import MAX_PATH_STEPS
    from tensfem.studies.cases import MAX_PRISM_STEPS

    doc = (ROOT / "docs" / "scenes.md").read_text(encoding="utf-8")
    limits = doc.split("## Limits checked before any work", 1)[1].split("\n## ", 1)[0]
    assert f"{MAX_PRISM_STEPS:,} steps" in limits and f"at least {0.95 / MAX_PRISM_STEPS:.3g}" in limits
    assert f"`[stop] max_steps` above {MAX_PATH_STEPS:,}" in limits
    from tensfem.selfstress import DENSE_LIMIT

    side = int(DENSE_LIMIT ** 0.5) // 100 * 100  # the largest square factor, rounded down to hundreds
    assert f"more than {DENSE_LIMIT:,} entries" in limits and f"about {side:,} free" in limits
