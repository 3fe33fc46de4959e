"""MkDocs hooks and a griffe extension for the parajax documentation site.

- The notebooks live in `notebooks/`, outside `docs/`; they are added to the
  site as pages (rendered by mkdocs-jupyter) that docs pages and the nav name
  `../notebooks/NAME.ipynb`, their path in the repository.
- A docs page may link a repository file outside `docs/` by its relative path
  (`../parajax/examples/basin.toml`, `../benchmarks/README.md`), so the link also works
  on the repository itself; such files are copied into the site under `repo/`.
- Every public name of `parajax` must have a `::: parajax.NAME` block in
  `docs/reference/`, exactly once.
- `RequireDocstrings` (loaded by mkdocstrings, see `mkdocs.yml`) warns about a
  public object without a docstring; `DocstringSections` reads parajax's
  `Fields:` sections as Google-style `Attributes:` (rendered as a table).

Each problem is a warning, which `mkdocs build --strict` turns into a failure.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import griffe
from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, Files, InclusionLevel

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
REFERENCE = DOCS / "reference"

log = logging.getLogger("mkdocs.hooks.parajax")

_LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)]*)?\)")
_BLOCK = re.compile(r"^:::\s+parajax\.([A-Za-z_][A-Za-z0-9_]*)\s*$", re.MULTILINE)


class _RepoFile(File):
    """A repository file outside `docs/`, copied as it is (never rendered)."""

    def is_documentation_page(self) -> bool:
        return False

    def is_static_page(self) -> bool:
        return False


def _linked_repo_files() -> set[Path]:
    """Files outside docs/ (inside the repository) that a docs page links to."""
    found = set()
    for page in DOCS.rglob("*.md"):
        for target in _LINK.findall(page.read_text(encoding="utf-8")):
            if "://" in target or target.startswith(("/", "mailto:")):
                continue
            path = (page.parent / target).resolve()
            if path.is_file() and ROOT in path.parents and DOCS not in path.parents:
                found.add(path)
    return found


def _notebooks() -> list[Path]:
    return sorted((ROOT / "notebooks").glob("*.ipynb"))


def _notebook_page(nb: Path, config) -> File:
    """The page of a notebook, named `../notebooks/NAME.ipynb` like its repository path.

    Docs pages and the nav name a notebook by that path relative to docs/, so
    the same link also works on the repository. The page is written to
    notebooks/NAME.html.
    """
    from mkdocs_jupyter.plugin import NotebookFile

    src = File(f"../notebooks/{nb.name}", str(DOCS), config.site_dir, config.use_directory_urls)
    page = NotebookFile(src, config.use_directory_urls, config.site_dir)
    dest = f"notebooks/{nb.stem}.html"
    page.dest_path = dest
    page.abs_dest_path = str(Path(config.site_dir) / dest)
    page.url = dest
    # Set explicitly: the default exclusion of dot-paths would drop a src_uri
    # that starts with "../".
    page.inclusion = InclusionLevel.INCLUDED
    return page


# After mkdocs-jupyter's on_files: the notebook pages are made here, whole.
@event_priority(-100)
def on_files(files: Files, config) -> Files:
    for nb in _notebooks():
        files.append(_notebook_page(nb, config))
    for path in sorted(_linked_repo_files() - set(_notebooks())):
        rel = path.relative_to(ROOT).as_posix()
        # The src_uri is the link as a docs page writes it, relative to docs/.
        files.append(
            _RepoFile(
                f"../{rel}",
                str(DOCS),
                config.site_dir,
                config.use_directory_urls,
                dest_uri=f"repo/{rel}",
                inclusion=InclusionLevel.NOT_IN_NAV,
            )
        )
    return files


def _public_names() -> list[str]:
    pkg = griffe.load("parajax", search_paths=[str(ROOT)], resolve_aliases=False)
    return sorted(name for name, member in pkg.members.items() if _is_public(name, member))


def _is_public(name: str, member) -> bool:
    # The flat API: every name bound in parajax/__init__.py without a leading
    # underscore (its re-exports and the `design` and `presets` modules), and
    # any submodule named without one.
    return not name.startswith("_")


def on_pre_build(config) -> None:
    documented: dict[str, list[str]] = {}
    for page in sorted(REFERENCE.glob("*.md")):
        for name in _BLOCK.findall(page.read_text(encoding="utf-8")):
            documented.setdefault(name, []).append(page.name)
    public = _public_names()
    for name in public:
        pages = documented.get(name, [])
        if not pages:
            log.warning(
                "parajax.%s is public but has no `::: parajax.%s` block in docs/reference/",
                name,
                name,
            )
        elif len(pages) > 1:
            log.warning("parajax.%s is documented more than once: %s", name, ", ".join(pages))
    for name in sorted(set(documented) - set(public)):
        log.warning("docs/reference/ documents parajax.%s, which is not a public name", name)


class RequireDocstrings(griffe.Extension):
    """Warn about each public object of parajax that has no docstring.

    Public objects: the names of the flat `parajax` namespace and the classes
    and functions in the `__all__` of its public submodules (`parajax.design`,
    `parajax.presets`). Fields and methods are documented in their class's
    docstring.
    """

    def __init__(self, package: str = "parajax") -> None:
        super().__init__()
        self.package = package

    def on_package(self, *, pkg, **kwargs) -> None:
        if pkg.name != self.package:
            return
        for name, member in pkg.members.items():
            if not _is_public(name, member):
                continue
            target = _resolve(member)
            if target is None:
                continue
            self._check(f"{pkg.name}.{name}", target)
            if target.is_module:
                for sub in target.exports or []:
                    obj = _resolve(target.members.get(sub))
                    if obj is not None and (obj.is_class or obj.is_function):
                        self._check(f"{pkg.name}.{name}.{sub}", obj)

    @staticmethod
    def _check(path: str, obj) -> None:
        if obj.docstring is None or not obj.docstring.value.strip():
            griffe.logger.warning(f"{path} is public but has no docstring")


class DocstringSections(griffe.Extension):
    """Read parajax's own section titles as the Google-style ones.

    `Fields:` (or `Fields (a note):`) lists an `eqx.Module`'s fields: it becomes
    `Attributes:`, the note a sentence before it. `Performance options:` lists
    keyword arguments: it becomes `Other Parameters:`.
    """

    _FIELDS = re.compile(
        r"^(?P<indent>[ \t]*)Fields(?: \((?P<note>[^)]*)\))?:[ \t]*$", re.MULTILINE
    )
    _OPTIONS = re.compile(r"^(?P<indent>[ \t]*)Performance options:[ \t]*$", re.MULTILINE)

    def on_instance(self, *, obj, **kwargs) -> None:
        doc = obj.docstring
        if doc is None:
            return
        text = self._FIELDS.sub(self._fields, doc.value)
        doc.value = self._OPTIONS.sub(r"\g<indent>Other Parameters:", text)

    @staticmethod
    def _fields(m: re.Match) -> str:
        indent, note = m["indent"], m["note"]
        head = f"{indent}Fields: {note}.\n\n" if note else ""
        return f"{head}{indent}Attributes:"


def _resolve(member):
    if member is None:
        return None
    try:
        return member.final_target if member.is_alias else member
    except griffe.AliasResolutionError:
        return None
