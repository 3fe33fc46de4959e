"""The documentation site builds strictly, and its checks catch what they claim.

`mkdocs build --strict` (mkdocs.yml) renders the docs pages, executes and renders
the notebooks and builds the API reference from the docstrings. Any warning fails
it: a broken link, a `::: parajax.NAME` block that does not resolve, a public
name without a block, a public object without a docstring, a docstring section
griffe cannot parse, or a notebook cell that raises.
"""

import importlib.util
import logging
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    spec = importlib.util.spec_from_file_location("parajax_docs_hooks", ROOT / "docs" / "hooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    # Document this checkout's parajax, whichever one is installed.
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    lines = r.stderr.splitlines()
    problems = [ln for ln in lines if ln.startswith(("WARNING", "ERROR"))]
    # The warnings, then the end of the log (a failing notebook's traceback).
    assert r.returncode == 0, "mkdocs build --strict failed:\n" + "\n".join(
        problems + ["..."] + lines[-30:]
    )
    return out


def test_site_builds_with_every_page(site):
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert (site / page.with_suffix(".html").name).is_file(), page.name
    assert (site / "index.html").is_file()
    assert (site / "search" / "search_index.json").is_file()


def test_notebooks_rendered_with_outputs_and_plots(site):
    notebooks = sorted((ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks
    for nb in notebooks:
        html = (site / "notebooks" / nb.with_suffix(".html").name).read_text()
        # Executed for the build: output areas and at least one embedded plot.
        assert "jp-OutputArea-output" in html, nb.name
        assert "data:image/png;base64," in html, f"{nb.name}: no plot in the rendered page"


def test_api_reference_documents_every_public_name(site):
    import parajax

    html = "".join(p.read_text() for p in (site / "reference").glob("*.html"))
    # (the suite's run-time type checks add `import jaxtyping` to every parajax module)
    public = [n for n in dir(parajax) if not n.startswith("_") and n != "jaxtyping"]
    assert len(public) > 30
    for name in public:
        assert f'id="parajax.{name}"' in html, f"parajax.{name} is not in the API reference"
    # Docstrings are rendered, not just the headings.
    assert "Integrate Eqs. 5" in html


def test_missing_reference_block_is_reported(tmp_path, monkeypatch, caplog):
    hooks = _hooks()
    for page in (ROOT / "docs" / "reference").glob("*.md"):
        text = page.read_text()
        (tmp_path / page.name).write_text(text.replace("::: parajax.cna_min\n", ""))
    (tmp_path / "extra.md").write_text("::: parajax.no_such_name\n")
    monkeypatch.setattr(hooks, "REFERENCE", tmp_path)
    with caplog.at_level(logging.WARNING, logger="mkdocs.hooks.parajax"):
        hooks.on_pre_build(None)
    messages = [r.getMessage() for r in caplog.records]
    assert any(m.startswith("parajax.cna_min is public but has no") for m in messages), messages
    assert any("parajax.no_such_name, which is not a public name" in m for m in messages)
    assert len(messages) == 2, messages


def test_missing_docstring_is_reported(tmp_path, caplog):
    import griffe

    # A package of another name: griffe would find the real parajax first.
    pkg = tmp_path / "fakepkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text(
        '"""Package."""\n'
        "from ._impl import documented as documented\n"
        "from ._impl import undocumented as undocumented\n"
        "from . import sub as sub\n"
    )
    (pkg / "_impl.py").write_text(
        'def documented():\n    """Has one."""\n\n\ndef undocumented():\n    pass\n'
    )
    (pkg / "sub" / "__init__.py").write_text(
        '"""Sub."""\n__all__ = ["Bare", "Fine"]\n\n\nclass Bare:\n    pass\n\n\n'
        'class Fine:\n    """Has one."""\n'
    )
    extensions = griffe.load_extensions(
        {f"{ROOT / 'docs' / 'hooks.py'}:RequireDocstrings": {"package": "fakepkg"}}
    )
    with caplog.at_level(logging.WARNING, logger="griffe"):
        griffe.load("fakepkg", search_paths=[str(tmp_path)], extensions=extensions)
    missing = sorted(
        m.group(1)
        for r in caplog.records
        if (m := re.match(r"(\S+) is public but has no docstring", r.getMessage()))
    )
    assert missing == ["fakepkg.sub.Bare", "fakepkg.undocumented"]


def test_fields_sections_are_read_as_attributes(tmp_path):
    import griffe

    (tmp_path / "fakefields.py").write_text(
        "class Thing:\n"
        '    """A thing.\n\n'
        "    Fields (all dimensionless):\n"
        "        k: the mass.\n"
        "        i: the inertia,\n"
        "            over two lines.\n"
        '    """\n'
    )
    extensions = griffe.load_extensions(f"{ROOT / 'docs' / 'hooks.py'}:DocstringSections")
    mod = griffe.load("fakefields", search_paths=[str(tmp_path)], extensions=extensions)
    sections = mod["Thing"].docstring.parse("google")
    kinds = [sec.kind.value for sec in sections]
    assert kinds == ["text", "attributes"], kinds
    assert "all dimensionless" in sections[0].value
    attrs = {a.name: a.description for a in sections[1].value}
    assert attrs == {"k": "the mass.", "i": "the inertia,\nover two lines."}


def test_links_to_repository_files_are_included(tmp_path, monkeypatch):
    hooks = _hooks()
    docs = tmp_path / "docs"
    docs.mkdir()
    (tmp_path / "examples").mkdir()
    (tmp_path / "examples" / "a.toml").write_text("x = 1\n")
    (docs / "page.md").write_text(
        "[a](../examples/a.toml) [gone](../examples/gone.toml) [web](https://x.org/a.md)\n"
    )
    monkeypatch.setattr(hooks, "ROOT", tmp_path)
    monkeypatch.setattr(hooks, "DOCS", docs)
    assert hooks._linked_repo_files() == {(tmp_path / "examples" / "a.toml").resolve()}


def test_docs_links_resolve():
    # The strict build checks the links of the site's pages; this also covers
    # the README and keeps the links working when browsing the repository.
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", page.read_text()):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), f"{page.name}: broken link {target}"
