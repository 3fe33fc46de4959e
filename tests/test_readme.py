"""The README cannot rot: every command and code block in it is run here.

* The set-up block must be exactly what `.ci/run` runs (CI executes it on a
  clean clone, which is the fresh-machine check of the two commands).
* Each Python block runs in a fresh interpreter (so float64-by-default is
  checked the way a new user meets it).
* Each `parajax ...` line of the other shell blocks runs as a subprocess and
  must exit 0 (`parajax reproduce` runs into a temporary folder).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"```(\w+)\n(.*?)```", README, flags=re.S)


def _commands():
    cmds = []
    for lang, body in BLOCKS[1:]:
        if lang != "bash":
            continue
        for line in body.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("parajax "):
                cmds.append(line)
    return cmds


def test_setup_block_is_what_ci_runs():
    lang, body = BLOCKS[0]
    assert lang == "bash"
    setup = [ln.strip() for ln in body.strip().splitlines()]
    assert setup[0].startswith("pip install -e") and "parajax reproduce" in setup[0]
    assert setup[1] == "pytest"
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    for line in setup:
        assert line in ci, f".ci/run must run the README command {line!r}"


@pytest.mark.parametrize("index", [i for i, (lang, _) in enumerate(BLOCKS) if lang == "python"])
def test_python_block_runs(index, tmp_path):
    code = BLOCKS[index][1]
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.parametrize("cmd", _commands())
def test_cli_command_runs(cmd, tmp_path):
    args = shlex.split(cmd)
    # commands that name files/examples from the repo run from its root;
    # outputs are redirected into the temporary folder.
    if args[1] == "reproduce":
        args = [a for a in args if a != "--out"]
        args = args[:2] + ["--out", str(tmp_path / "out"), "--no-progress"]
    env = dict(os.environ, MPLBACKEND="Agg")
    cwd = ROOT
    # every output the command writes goes into the temporary folder
    for flag in ("--out", "--plot"):
        if flag in args and args[1] != "reproduce":
            j = args.index(flag)
            args[j + 1] = str(tmp_path / os.path.basename(args[j + 1]))
    if args[1] == "init":
        args = args[:2] + [str(tmp_path / os.path.basename(args[2]))]
    r = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=900, env=env)
    assert r.returncode == 0, f"{cmd}\n{r.stdout[-1500:]}\n{r.stderr[-1500:]}"
    if args[1] == "reproduce":
        import json

        out = tmp_path / "out"
        for name in ["report.md", "report.json", "table1.md", "table2.md"] + [
            f"fig{n}.png" for n in (2, 3, 4, 5, 6, 7, 8, 9, 11)
        ]:
            assert (out / name).exists(), name
        rows = json.loads((out / "report.json").read_text())["rows"]
        assert rows and all(r["verdict"] for r in rows)
        # the committed reproduction table must be what the code produces now
        committed = (ROOT / "docs" / "reproduction.md").read_text()
        for r in rows:
            assert f"| {r['name']} |" in committed, f"docs/reproduction.md lacks {r['name']!r}"
            line = next(ln for ln in committed.splitlines() if ln.startswith(f"| {r['name']} |"))
            assert r["verdict"] in line, f"verdict of {r['name']!r} changed: {r['verdict']}"
