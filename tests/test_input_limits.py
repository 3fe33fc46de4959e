"""Input files that could exhaust the machine, and numbers that overflow.

Config files and design specs must be regular files under a size cap,
checked before a byte is read: /dev/zero, a FIFO that never sends or a huge
file is refused at once with one line and exit code 2. Sizes a design spec
implies (starts, steps, grid points) are capped before anything is
allocated. A 400-digit integer, an integer literal over Python's digit limit
and 5000 nested arrays are one-line input errors, not tracebacks.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap

import pytest

from parajax import design as d
from parajax._cli import main
from parajax._files import MAX_INPUT_BYTES

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CONFIG = """\
[system]
k = 1.0
i = 1.0
r_c = 0.1
r_ch = 0.1
C_T0 = 0.7

[aero]
preset = "white-wolf"
"""

SPEC = """\
[canopy]
mass = 2.0
diameter = 5.0

[payload]
mass = 50.0

[design]
line_length = [3.0, 12.0]
porosity = [0.0, 0.3]

[optimizer]
steps = 5
starts = 1
"""

# Runs the CLI in a child process and reports its exit code, stderr, peak
# RSS and CPU time. This small parent is itself a fresh process, so
# RUSAGE_CHILDREN holds that one child only (not every subprocess the test
# session ever ran).
_MEASURE = textwrap.dedent(
    """
    import json, resource, subprocess, sys, time
    t = time.monotonic()
    try:
        p = subprocess.run(
            [sys.executable, "-m", "parajax._cli", *sys.argv[1:]],
            capture_output=True, text=True, timeout=240,
        )
        code, err = p.returncode, p.stderr
    except subprocess.TimeoutExpired:
        code, err = "timeout", ""
    wall = time.monotonic() - t
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(json.dumps({"code": code, "stderr": err, "wall": wall,
                      "cpu": ru.ru_utime + ru.ru_stime, "maxrss_kb": ru.ru_maxrss}))
    """
)


def _measure(argv):
    env = {**os.environ, "PYTHONPATH": REPO + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run(
        [sys.executable, "-c", _MEASURE, *argv],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=REPO,
    )
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "never_written.fifo"
    os.mkfifo(path)
    return str(path)


def _one_line(err, command):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"parajax {command}: error: "), lines[0]
    return lines[0]


@pytest.mark.parametrize("kind", ["/dev/zero", "fifo"])
@pytest.mark.parametrize("where", ["config", "design"])
def test_device_and_fifo_refused_fast_and_small(kind, where, fifo):
    path = fifo if kind == "fifo" else "/dev/zero"
    argv = ["stability", "--config", path] if where == "config" else ["design", path]
    r = _measure(argv)
    assert r["code"] == 2, r
    line = _one_line(r["stderr"], argv[0])
    assert "is not a regular file" in line and path in line, line
    # Peak RSS of the child, interpreter and JAX import included. Reading
    # /dev/zero used to grow without bound; a FIFO used to block forever.
    assert r["maxrss_kb"] < 300 * 1024, r
    # CPU time (user + system) of the child: the refusal costs the import of
    # the package and nothing more. Wall time on a shared, loaded machine is
    # noisier, so it only gets a generous bound.
    assert r["cpu"] < 5.0, r
    assert r["wall"] < 60.0, r


def test_oversized_files_refused_before_reading(tmp_path, capsys):
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:  # sparse: costs no disk, would cost memory to read
        fh.truncate(MAX_INPUT_BYTES + 1)
    assert main(["stability", "--config", str(big)]) == 2
    line = _one_line(capsys.readouterr().err, "stability")
    assert re.search(rf"config file is {MAX_INPUT_BYTES + 1} bytes; the limit is", line), line
    assert main(["design", str(big)]) == 2
    line = _one_line(capsys.readouterr().err, "design")
    assert "design spec is" in line and "the limit is" in line, line


def test_missing_config_has_no_line_number(tmp_path, capsys):
    path = str(tmp_path / "absent.toml")
    assert main(["stability", "--config", path]) == 2
    line = _one_line(capsys.readouterr().err, "stability")
    assert f"{path}: cannot read config file: No such file or directory" in line, line
    assert ":0:" not in line
    assert main(["stability", "--config", ""]) == 2
    assert "empty path" in _one_line(capsys.readouterr().err, "stability")


def test_aero_table_must_be_a_regular_file(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG.replace('preset = "white-wolf"', 'table = "/dev/zero"'))
    assert main(["stability", "--config", str(cfg)]) == 2
    line = _one_line(capsys.readouterr().err, "stability")
    assert "key 'aero.table'" in line and "aero table is not a regular file" in line, line


@pytest.mark.parametrize(
    "text, key",
    [
        (CONFIG.replace("k = 1.0", "k = " + "9" * 400), "system.k"),
        (CONFIG.replace("C_T0 = 0.7", "C_T0 = -" + "9" * 400), "system.C_T0"),
    ],
    ids=["k", "C_T0"],
)
def test_config_huge_integer_is_one_line(tmp_path, capsys, text, key):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    assert main(["stability", "--config", str(cfg)]) == 2
    line = _one_line(capsys.readouterr().err, "stability")
    assert re.search(rf":\d+: key '{key}': must be in .*got an integer of 400 digits", line), line


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("mass = 50.0", "mass = " + "9" * 400, "payload.mass"),
        ("steps = 5", "steps = " + "9" * 400, "optimizer.steps"),
        (
            "line_length = [3.0, 12.0]",
            "line_length = [3.0, " + "9" * 400 + "]",
            "design.line_length",
        ),
    ],
    ids=["payload.mass", "optimizer.steps", "design.line_length"],
)
def test_design_huge_integer_is_one_line(tmp_path, capsys, old, new, key):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.replace(old, new))
    assert main(["design", str(spec)]) == 2
    line = _one_line(capsys.readouterr().err, "design")
    assert f"key '{key}'" in line and "400 digits" in line, line


@pytest.mark.parametrize("command", ["stability", "design"])
def test_deep_nesting_and_digit_limit_are_one_line(tmp_path, capsys, command):
    base = CONFIG if command == "stability" else SPEC
    for extra, message in (
        ("x = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
        ("x = " + "7" * 5000 + "\n", "a value cannot be read"),
    ):
        path = tmp_path / "f.toml"
        path.write_text(extra + base)
        argv = (
            ["stability", "--config", str(path)] if command == "stability" else [command, str(path)]
        )
        assert main(argv) == 2
        line = _one_line(capsys.readouterr().err, command)
        assert message in line and str(path) in line, line


def test_newline_in_a_quoted_key_stays_one_line(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG + '"bad\\nkey" = 1\n')
    assert main(["stability", "--config", str(cfg)]) == 2
    line = _one_line(capsys.readouterr().err, "stability")
    assert "bad\\nkey" in line, line
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.replace("[optimizer]", '[optimizer]\n"x\\ny" = 1'))
    assert main(["design", str(spec)]) == 2
    assert "x\\ny" in _one_line(capsys.readouterr().err, "design")


@pytest.mark.parametrize(
    "optimizer, message",
    [
        ("starts = 100000000", r"key 'optimizer.starts': expected an integer in \[1, 4096\]"),
        ("steps = 1000000", r"key 'optimizer.steps': expected an integer in \[1, 100000\]"),
        ("seed = -1", r"key 'optimizer.seed': expected an integer in \[0, "),
        # 4096 starts with the default 1000 steps
        ("starts = 4096", r"starts \* \(steps \+ 1\) = 4100096 optimiser points is over"),
        ("steps = 100000\nstarts = 64", r"starts \* \(steps \+ 1\) = 6400064 optimiser"),
    ],
    ids=["starts", "steps", "seed", "starts-x-default-steps", "starts-x-steps"],
)
def test_design_sizes_refused_before_allocating(tmp_path, capsys, optimizer, message):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.split("[optimizer]")[0] + "[optimizer]\n" + optimizer + "\n")
    assert main(["design", str(spec)]) == 2
    line = _one_line(capsys.readouterr().err, "design")
    assert re.search(message, line), line


def test_design_grid_cap(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    assert main(["design", str(spec), "--grid", "100000"]) == 2
    line = _one_line(capsys.readouterr().err, "design")
    assert re.search(r"--grid 100000: .*over the limit of 4000000", line), line


def test_design_api_caps():
    problem = d.Problem(
        canopy_mass=2.0,
        diameter=5.0,
        payload_mass=50.0,
        line_length=(3.0, 12.0),
        aero=d.FixedCoefficients(0.7, d.PolynomialAero(0.436, 0.552, -0.1)),
    )
    with pytest.raises(
        ValueError, match=r"starts must be an integer in \[1, 4096\], got 100000000"
    ):
        d.optimize(problem, starts=100_000_000)
    with pytest.raises(ValueError, match=r"steps must be an integer in \[1, 100000\]"):
        d.optimize(problem, steps=10**6)
    with pytest.raises(ValueError, match=r"grid_search: n_x \* n_porosity = 10000000000 points"):
        d.grid_search(problem, n=100_000)


@pytest.mark.parametrize(
    "objective, message",
    [
        (
            "margin = " + "9" * 400,
            r"key 'objective.margin': weight must be a number, got an integer of 400 digits",
        ),
        (
            "pitch_threshold = { t1 = " + "9" * 400 + " }",
            r"key 'objective.pitch_threshold.t1': must be a number, got an integer of 400 digits",
        ),
        (
            "pitch_threshold = { direction = [" + "9" * 400 + ", 0, 0, 0] }",
            r"key 'objective.pitch_threshold': int too large to convert to float",
        ),
    ],
    ids=["weight", "t1", "direction"],
)
def test_design_objective_huge_integer_is_one_line(tmp_path, capsys, objective, message):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC + "\n[objective]\n" + objective + "\n")
    assert main(["design", str(spec)]) == 2
    line = _one_line(capsys.readouterr().err, "design")
    # the line of the [objective] entry (the spec's last line)
    n = (SPEC + "\n[objective]\n").count("\n") + 1
    assert re.search(f"{re.escape(str(spec))}:{n}: " + message, line), line
