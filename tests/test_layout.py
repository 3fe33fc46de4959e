"""The package's layout rules, checked on its source (docs/architecture.md).

* no module imports another module's private (underscore) names; private
  modules themselves may be imported;
* no `hasattr` protocols: dispatch on declared types (an allow-list, with a
  reason per entry, covers objects of third-party libraries);
* no library module imports the command line;
* no file in `parajax/` is over 600 lines.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "parajax"
SOURCES = sorted(PKG.rglob("*.py"))

# file (relative to parajax/) -> why its hasattr is not a protocol of ours
HASATTR_ALLOWED = {
    "_cli/common.py": "JSON output of third-party array objects (numpy and JAX arrays, scalars)",
}


def _rel(path: Path) -> str:
    return path.relative_to(PKG).as_posix()


def _resolve(path: Path, node: ast.ImportFrom) -> Path | None:
    """The directory or file an in-package `from ... import` names, else None."""
    if node.level == 0:
        if not (node.module or "").startswith("parajax"):
            return None
        base = PKG.parent
        parts = node.module.split(".")
    else:
        base = path.parent
        for _ in range(node.level - 1):
            base = base.parent
        parts = node.module.split(".") if node.module else []
    return base.joinpath(*parts)


def _is_module(target: Path, name: str) -> bool:
    return (target / f"{name}.py").exists() or (target / name / "__init__.py").exists()


def _imports():
    for path in SOURCES:
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                yield path, node


def test_no_cross_module_imports_of_private_names():
    bad = []
    for path, node in _imports():
        target = _resolve(path, node)
        if target is None:
            continue
        for alias in node.names:
            name = alias.name
            if name.startswith("_") and not name.startswith("__"):
                if not _is_module(target, name):
                    bad.append(f"{_rel(path)}:{node.lineno}: {name}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_no_hasattr_protocols():
    bad = []
    for path in SOURCES:
        if _rel(path) in HASATTR_ALLOWED:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "hasattr":
                bad.append(f"{_rel(path)}:{node.lineno}")
    assert not bad, "hasattr in parajax/ (dispatch on declared types):\n" + "\n".join(bad)
    for rel in HASATTR_ALLOWED:
        assert (PKG / rel).exists(), f"stale allow-list entry {rel}"


def test_library_never_imports_the_cli():
    bad = []
    for path in SOURCES:
        if _rel(path).startswith("_cli/"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom):
                target = _resolve(path, node)
                if target is not None:
                    names = [str(target.relative_to(PKG.parent))] + [
                        str((target / a.name).relative_to(PKG.parent)) for a in node.names
                    ]
            elif isinstance(node, ast.Import):
                names = [a.name.replace(".", "/") for a in node.names]
            if any(n == "parajax/_cli" or n.startswith("parajax/_cli/") for n in names):
                bad.append(f"{_rel(path)}:{node.lineno}")
    assert not bad, "library modules importing the CLI:\n" + "\n".join(bad)


def test_no_file_over_600_lines():
    long = {_rel(p): n for p in SOURCES if (n := len(p.read_text().splitlines())) > 600}
    assert not long, f"files over 600 lines: {long}"


def test_the_checks_catch_what_they_look_for(tmp_path):
    # A private name imported from a sibling module is caught, a private
    # module is not.
    (tmp_path / "_a.py").write_text("_x = 1\n")
    (tmp_path / "_b.py").write_text("")
    src = tmp_path / "c.py"
    src.write_text("from ._a import _x\nfrom . import _b\n")
    nodes = [n for n in ast.walk(ast.parse(src.read_text())) if isinstance(n, ast.ImportFrom)]
    flagged = [
        a.name
        for n in nodes
        for a in n.names
        if a.name.startswith("_") and not _is_module(_resolve(src, n), a.name)
    ]
    assert flagged == ["_x"]
