"""`lvca fmu validate` loads the FMU: a garbage binary, a wrong GUID, a refused
parameter and a binary that crashes when loaded are problems (exit 1) that name
the FMU file, the FMI call and the FMU's own log line; the good FMU is OK (exit 0).
`lvca fmu info` on a file that is no FMU exits 1. All through the CLI: as a subprocess for the
good FMU, the crash and `info` (the exit codes of the process), else orchestrator.cli.main in
this process (validate loads each FMU in a child process of its own either way).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from _fault_fmu import write_fault_scenario
from _foreign_fmus import rewrite_fmu
from models import build
from orchestrator.cli import main

PROJECT = Path(__file__).resolve().parent.parent
GUID = b"{b98300b2-376c-4968-b968-93d92e98b3a9}"


def lvca(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], cwd=PROJECT,
                          capture_output=True, text=True, timeout=120)


def lvca_here(capsys, *args: str) -> subprocess.CompletedProcess:
    """The same command through orchestrator.cli.main in this process: its exit code and output."""
    capsys.readouterr()
    code = main([*map(str, args)])
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, out, err)


@pytest.fixture(scope="module")
def unicycle() -> Path:
    build.ensure_built(quiet=True)
    return build.fmu_path("Unicycle", 2)


def unicycle_scenario(path: Path, fmu: Path, parameters: str) -> Path:
    path.write_text(f'''name = "validate_test"
[[robots]]
name = "solo"
fmu = "{fmu}"
goal = [1.0, 0.0]
[robots.parameters]
{parameters}
[robots.operator]
type = "scripted"
v_ref = 0.1
omega_ref = 0.0
''', encoding="utf-8")
    return path


def test_the_good_fmu_is_ok(unicycle, tmp_path):
    result = lvca("fmu", "validate", unicycle,
                  "--scenario", unicycle_scenario(tmp_path / "s.toml", unicycle, "m = 25.0\nx0 = 1.0"))
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip().endswith(f"{unicycle}: OK")


def test_a_garbage_binary(unicycle, tmp_path, capsys):
    bad = rewrite_fmu(unicycle, tmp_path / "garbage.fmu",
                      members=lambda name, data: os.urandom(len(data)) if name.endswith(".so") else data)
    result = lvca_here(capsys, "fmu", "validate", bad)
    assert result.returncode == 1
    assert f"FMU '{bad}'" in result.stdout
    assert "loading the shared library (dlopen) failed" in result.stdout
    assert "binaries/linux64/Unicycle.so: invalid ELF header" in result.stdout
    assert "export or build the FMU again" in result.stdout and "1 problem(s)" in result.stdout


def test_a_wrong_guid(unicycle, tmp_path, capsys):
    bad = rewrite_fmu(unicycle, tmp_path / "guid.fmu", members=lambda name, data: data.replace(
        GUID, b"{00000000-376c-4968-b968-93d92e98b3a9}") if name == "modelDescription.xml" else data)
    result = lvca_here(capsys, "fmu", "validate", bad)
    assert result.returncode == 1
    assert f"FMU '{bad}'" in result.stdout and "fmi2Instantiate failed" in result.stdout
    # the FMU's own log line
    assert ("fmi2Instantiate: GUID {00000000-376c-4968-b968-93d92e98b3a9} does not match this "
            "binary's {b98300b2-376c-4968-b968-93d92e98b3a9}") in result.stdout
    assert "export the FMU again" in result.stdout


@pytest.mark.parametrize("fmi_version, call", [(2, "fmi2SetReal"), (3, "fmi3SetFloat64")])
def test_a_parameter_the_unicycle_refuses(unicycle, tmp_path, capsys, fmi_version, call):
    fmu = build.fmu_path("Unicycle", fmi_version)
    scenario = unicycle_scenario(tmp_path / "s.toml", fmu, "m = -30.0")
    result = lvca_here(capsys, "fmu", "validate", fmu, "--scenario", scenario, "--robot", "solo")
    assert result.returncode == 1
    assert f"FMU '{fmu}' (robot 'solo'): {call} returned Error. FMU log:" in result.stdout
    assert f"FMU log: [Error] {call}: m = -30 is out of range: it must be > 0" in result.stdout
    assert "correct it in robots.parameters" in result.stdout


@pytest.mark.parametrize("parameter, line", [
    ("refuse = 1.0", "fmi2SetReal: refuse = 1 is out of range: it must be 0"),
    ("m = 0.0", "fmi2SetReal: m = 0 is out of range: it must be > 0"),
])
def test_a_parameter_the_fault_fmu_refuses(fault_fmu, tmp_path, parameter, line, capsys):
    name, value = parameter.split(" = ")
    scenario = write_fault_scenario(tmp_path / "s.toml", fault_fmu, {name: float(value)})
    result = lvca_here(capsys, "fmu", "validate", fault_fmu, "--scenario", scenario, "--robot", "robot1")
    assert result.returncode == 1 and line in result.stdout, result.stdout
    # robot2 of the same scenario has no fault
    ok = lvca_here(capsys, "fmu", "validate", fault_fmu, "--scenario", scenario, "--robot", "robot2")
    assert ok.returncode == 0, ok.stdout


def test_nan_outputs_after_initialisation(fault_fmu, tmp_path, capsys):
    scenario = write_fault_scenario(tmp_path / "s.toml", fault_fmu, {"nan_at": 0.0}, robots=1)
    result = lvca_here(capsys, "fmu", "validate", fault_fmu, "--scenario", scenario)
    assert result.returncode == 1
    assert "fmi2GetReal after initialisation at t = 0 s returned non-finite outputs" in result.stdout


def test_a_binary_that_crashes_when_loaded(unicycle, tmp_path):
    """A shared library whose constructor segfaults: validate reports it and lives on."""
    source = tmp_path / "boom.c"
    source.write_text('#include <signal.h>\n#include <stdio.h>\n'
                      '__attribute__((constructor)) static void boom(void) {\n'
                      '    fputs("boom: crashing on load\\n", stderr); raise(SIGSEGV);\n}\n')
    library = tmp_path / "boom.so"
    subprocess.run([shutil.which("cc") or "cc", "-shared", "-fPIC", str(source), "-o", str(library)], check=True)
    bad = rewrite_fmu(unicycle, tmp_path / "crash.fmu",
                      members=lambda name, data: library.read_bytes() if name.endswith(".so") else data)
    result = lvca("fmu", "validate", bad)
    assert result.returncode == 1, result.stdout + result.stderr
    assert f"FMU '{bad}' (robot '(default mapping)'): the FMU crashed the process (SIGSEGV)" in result.stdout
    assert "boom: crashing on load" in result.stdout  # what the FMU said before it died


@pytest.mark.parametrize("content", [None, b"not a zip archive"])
def test_info_on_a_file_that_is_no_fmu(tmp_path, content, capsys):
    path = tmp_path / "plant.fmu"
    if content is not None:
        path.write_bytes(content)
    for command in ("info", "validate"):
        result = lvca_here(capsys, "fmu", command, path)
        assert result.returncode == 1, (command, result.stdout, result.stderr)
        text = result.stdout + result.stderr
        assert ("does not exist" if content is None else "is not a zip archive") in text
        assert "Traceback" not in text


def test_info_on_the_good_fmu(unicycle):
    result = lvca("fmu", "info", unicycle)
    assert result.returncode == 0 and "FMI 2.0, model 'Unicycle'" in result.stdout
