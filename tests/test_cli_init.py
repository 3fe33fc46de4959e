"""`parajax init`: what it writes, and the targets it refuses."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from parajax._cli.main import main
from parajax._config import EXAMPLE_CONFIG

ROOT = Path(__file__).resolve().parents[1]


def test_example_config_is_the_personnel_example_with_a_measured_range_slope():
    # White & Wolf (1968): the ten canopies of Ref. 2 have 0 <= C_Na <= 0.4
    # and -0.4 <= C_Ta <= 0
    assert EXAMPLE_CONFIG == (ROOT / "parajax" / "examples" / "personnel.toml").read_text()
    aero = tomllib.loads(EXAMPLE_CONFIG)["aero"]
    assert 0.0 < aero["C_Na"] <= 0.4 and -0.4 <= aero["C_Ta"] <= 0.0


def _init(*argv):
    """`parajax init` in a subprocess: a write that blocks must fail the test, not hang it."""
    return subprocess.run(
        [sys.executable, "-m", "parajax._cli", "init", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_force_refuses_a_fifo(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    r = _init(str(fifo), "--force")
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "is not a regular file" in r.stderr


@pytest.mark.skipif(not os.path.exists(os.devnull), reason="needs a null device")
def test_force_refuses_a_device(capsys):
    assert main(["init", os.devnull, "--force"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{os.devnull} exists and is not a regular file" in err


def test_force_overwrites_a_regular_file_and_a_link_to_one(tmp_path, capsys):
    target = tmp_path / "old.toml"
    target.write_text("junk")
    link = tmp_path / "link.toml"
    link.symlink_to(target)
    assert main(["init", str(link), "--force"]) == 0
    assert target.read_text() == EXAMPLE_CONFIG
    capsys.readouterr()
