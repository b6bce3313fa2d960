"""What ``lvca`` imports to start: each command only its own module, the run path neither the plots
nor the live server nor lxml; and the help reads as when every command was imported."""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator import cli
from orchestrator.cli.commands import COMMANDS, HELP

ROOT = Path(__file__).resolve().parent.parent


def _help(parser: argparse.ArgumentParser, argv: list[str]) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        parser.parse_args(argv)
    return out.getvalue()


def _subcommands(parser):
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def test_the_table_is_what_the_modules_add():
    """COMMANDS lists every command, in the order of `lvca -h`, with the help its module gives."""
    sub = _subcommands(cli.build_parser())
    assert [a.dest for a in sub._choices_actions] == list(COMMANDS)
    assert {a.dest: a.help for a in sub._choices_actions} == HELP


@pytest.mark.parametrize("name", [n for n in COMMANDS if n not in ("analyze", "study")])
def test_a_command_help_is_unchanged(name, monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    full = _help(cli.build_parser(), [name, "-h"])
    assert full.startswith(f"usage: lvca {name}")
    assert _help(cli.build_parser(sweep=name == "sweep", only=name), [name, "-h"]) == full


def test_lvca_help_is_unchanged(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    assert _help(cli.build_parser(sweep=False, only=None), ["-h"]) == _help(cli.build_parser(), ["-h"])


_PROBE = """
import json, sys
from orchestrator.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def _modules(tmp_path, *args) -> set[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", _PROBE, *map(str, args)], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    assert answer["code"] == 0, done.stderr
    return set(answer["modules"])


def _loaded(modules: set[str], *packages: str) -> list[str]:
    return sorted(m for m in modules if m.split(".")[0] in packages or any(m.startswith(p + ".") or m == p
                                                                               for p in packages))


def test_a_run_imports_no_plots_live_server_or_lxml(tmp_path):
    """A tiny `lvca run` of the paper scenario, in a child process: what was imported at its end.
    Its filter is the paper variant: the safe one measures the plant's braking on its first run
    (with scipy's linprog; seconds), then takes it from the cache, as users' runs do."""
    text = cli.DEFAULT_SCENARIO.read_text(encoding="utf-8")
    assert text.count('variant = "safe"') == 1
    scenario = tmp_path / "paper.toml"
    scenario.write_text(text.replace('variant = "safe"', 'variant = "paper"'), encoding="utf-8")
    modules = _modules(tmp_path, "run", scenario, "--step", "0.001", "--t-end", "0.01", "--quiet",
                       "--out", tmp_path / "r")
    assert "orchestrator.master" in modules and "orchestrator.cli.run" in modules  # it did run
    assert _loaded(modules, "matplotlib", "scipy", "lxml", "dask", "distributed", "pandas") == []
    assert _loaded(modules, "orchestrator.plots", "orchestrator.live", "orchestrator.sweep", "analysis") == []
    others = {f"orchestrator.cli.{module}" for module, _ in COMMANDS.values()} - {"orchestrator.cli.run"}
    assert sorted(others & modules) == []
    assert "orchestrator.progress" not in modules  # --quiet: no bar
    assert (tmp_path / "r" / "signals.csv").is_file()


def test_listing_the_commands_imports_none_of_them(tmp_path):
    """`lvca -h` (every command listed, none added) imports no command's module."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", "import sys; from orchestrator.cli import build_parser; "
                           "build_parser(sweep=False, only=None); print(' '.join(sorted(sys.modules)))"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    loaded = set(done.stdout.split())
    assert "orchestrator.cli.commands" in loaded
    assert sorted({f"orchestrator.cli.{module}" for module, _ in COMMANDS.values()} & loaded) == []
    assert _loaded(loaded, "fmpy", "orchestrator.master", "orchestrator.fmu") == []
