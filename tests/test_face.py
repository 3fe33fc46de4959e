"""The package's face: `import parajax` without side effects, a CLI whose help
loads no JAX, float64 whichever public name comes first, help that answers."""

from __future__ import annotations

import argparse
import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import parajax
from parajax._cli.common import PITCH_HELP, PRESET_NAMES
from parajax._cli.main import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, **env) -> str:
    """Run `code` in a fresh interpreter; its last stdout line."""
    full_env = {**os.environ, **env}
    full_env.pop("EQX_ON_ERROR", None)
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=full_env,
        timeout=300,
        check=True,
    )
    return out.stdout.strip().splitlines()[-1]


def test_import_parajax_leaves_the_environment_unchanged():
    code = (
        "import os, sys, json\n"
        "before = dict(os.environ)\n"
        "import parajax\n"
        "lazy = 'jax' not in sys.modules\n"
        "parajax.System, parajax.presets.white_wolf()\n"
        "print(json.dumps({'same': dict(os.environ) == before, 'lazy': lazy}))\n"
    )
    assert json.loads(_python(code)) == {"same": True, "lazy": True}


def test_init_reads_no_argv_and_sets_nothing():
    tree = ast.parse((ROOT / "parajax" / "__init__.py").read_text(encoding="utf-8"))
    names = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    names |= {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert "argv" not in names and "environ" not in names
    assert "sys" not in imported and "os" not in imported


@pytest.mark.parametrize("first", ["simulate", "presets", "design", "System"])
def test_float64_whichever_public_name_comes_first(first):
    code = (
        "import parajax, jax\n"
        f"getattr(parajax, {first!r})\n"
        "import jax.numpy as jnp\n"
        "print(jax.config.jax_enable_x64, jnp.asarray(1.0).dtype)\n"
    )
    assert _python(code) == "True float64"


@pytest.mark.parametrize("module", ["parajax._system", "parajax._simulate", "parajax.design"])
def test_float64_through_a_private_module(module):
    """A sweep worker imports the private modules directly: float64 there too."""
    code = f"import {module}\nimport jax.numpy as jnp\nprint(jnp.asarray(1.0).dtype)\n"
    assert _python(code) == "float64"


def test_cli_entry_and_help_load_no_jax():
    code = (
        "import sys\n"
        "import parajax._cli.main\n"
        "from parajax._cli.main import main\n"
        "assert 'jax' not in sys.modules and 'numpy' not in sys.modules, 'import'\n"
        "for argv in (['--help'], ['simulate', '--help'], ['sweep', '--help'], ['--version']):\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "heavy = sorted(k for k in ('jax', 'numpy', 'diffrax', 'equinox') if k in sys.modules)\n"
        "print(heavy)\n"
    )
    assert _python(code) == "[]"


def test_the_command_sets_eqx_on_error_and_float64_before_equinox_loads():
    code = (
        "from parajax._cli.main import _prepare_runtime\n"
        "_prepare_runtime()\n"
        "import jax, equinox._config as c\n"
        "print(c.EQX_ON_ERROR, jax.config.jax_enable_x64)\n"
    )
    assert _python(code, PARAJAX_CACHE_DIR=os.devnull + "-none") == "nan True"


def test_lazy_names_are_the_module_objects():
    import parajax._simulate

    for name, (module, attr) in parajax._LAZY.items():
        obj = getattr(parajax, name)
        mod = sys.modules[f"parajax.{module}"]
        assert obj is (mod if attr is None else getattr(mod, attr)), name
    assert set(parajax._LAZY) <= set(dir(parajax))
    assert parajax.simulate is parajax._simulate.simulate
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        parajax.nope  # noqa: B018


def test_preset_names_in_the_help_are_the_presets():
    assert set(PRESET_NAMES) == set(parajax.presets.PRESETS)


def _options(parser):
    return [
        a
        for a in parser._actions
        if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))
    ]


def test_every_option_has_help_and_shows_its_default():
    parser = build_parser()
    for name, sub in parser.commands.items():
        formatter = sub._get_formatter()
        for action in _options(sub):
            assert action.help, f"{name} {action.option_strings or action.dest} has no help"
            shown = formatter._get_help_string(action)
            d = action.default
            if action.option_strings and not (d is None or d is False or d == []):
                assert "default" in shown, f"{name} {action.option_strings} hides its default"


def test_simulate_help_names_presets_tolerances_and_the_pitch_sign(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for preset in PRESET_NAMES:
        assert preset in text
    assert "--rtol RTOL relative tolerance of the solver (default: 1e-08)" in text
    assert "--atol ATOL absolute tolerance of the solver (default: 1e-10)" in text
    assert " ".join(PITCH_HELP.split()) in text and "alpha = alpha0 - pitch at t* = 0" in text


def test_top_level_help_names_presets_and_the_pitch_sign(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(p in text for p in PRESET_NAMES) and "alpha = alpha0 - pitch at t* = 0" in text
    assert "examples" in text and "simulate" in text


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"parajax {parajax.__version__}"


@pytest.mark.parametrize(
    "argv, needle",
    [
        ([], "the following arguments are required: COMMAND"),
        (["bogus"], "invalid choice: 'bogus'"),
        (["--bogus"], "the following arguments are required: COMMAND"),
        (["simulate", "--pitch", "x"], "argument --pitch: invalid float value: 'x'"),
    ],
)
def test_usage_errors_are_one_line(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "usage:" not in err


def test_python_dash_m_runs_the_command():
    out = subprocess.run(
        [sys.executable, "-m", "parajax._cli", "--version"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert out.stdout.strip() == f"parajax {parajax.__version__}"


def test_progress_notes_go_to_a_terminal_only(capsys, monkeypatch):
    from parajax._cli.common import note

    note("compiling the solver")  # stderr is captured, not a terminal: silent
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    note("compiling the solver")
    assert capsys.readouterr().err == "compiling the solver\n"
    note("compiling the solver", show=False)
    assert capsys.readouterr().err == ""
