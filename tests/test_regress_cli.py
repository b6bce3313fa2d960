"""``lvca regress`` on a user's own scenario, through the command line: make a reference, pass,
fail with one summary line naming the worst signal and its robot, tell a changed FMU from a
changed scenario, and refuse bad input with exit status 2."""
from __future__ import annotations

import re
import shlex
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from models import build
from orchestrator.cli import main
from orchestrator.regress.tolerances import tolerance_of
from orchestrator.run import simulate
from orchestrator import load_scenario
from orchestrator.units import SIGNALS

SHIPPED = Path(__file__).resolve().parent.parent / "scenarios" / "scripted_head_on.toml"
#: a line added under the left robot's initial heading, in its [robots.parameters]
LEFT_PARAMETERS = "theta0 = 0.0\n"


def user_scenario(folder: Path, *, plant: str | None = None, t_end: float = 5.0, name="my_fleet") -> Path:
    """A shipped scenario copied into a user's folder, shortened; with ``plant`` the left robot
    uses a copy of our Unicycle FMU of that name, next to the scenario."""
    text = SHIPPED.read_text().replace("t_end = 20.0", f"t_end = {t_end!r}")
    assert f"t_end = {t_end!r}" in text and text.count(LEFT_PARAMETERS) == 1
    if plant is not None:
        shutil.copy(build.fmu_path("Unicycle", 2), folder / plant)
        text = text.replace('fmu = "{fmus}/2.0/Unicycle.fmu"', f'fmu = "{plant}"', 1)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def change_left_plant(path: Path, line: str = "Kp_v = 50.0") -> None:
    path.write_text(path.read_text().replace(LEFT_PARAMETERS, LEFT_PARAMETERS + line + "\n"))


def regress(capsys, *args) -> tuple[int, list[str], str]:
    """Exit status, stdout lines and stderr of ``lvca regress ARGS``."""
    status = main(["regress", *map(str, args)])
    out, err = capsys.readouterr()
    return status, out.splitlines(), err


@pytest.fixture(scope="module", autouse=True)
def fmus():
    build.ensure_built(quiet=True)


def _worst_by_brute_force(before: Path, after: Path) -> tuple[str, float]:
    """The column furthest over its tolerance, from two full runs compared here, every 10th row."""
    runs = [simulate(load_scenario(p)) for p in (before, after)]
    worst, excess = None, -1.0
    for i, robot in enumerate(runs[0].robot_names):
        for j, (signal, _) in enumerate(SIGNALS):
            a, b = (r.signals[::10, i, j] for r in runs)
            atol, rtol = tolerance_of(f"{robot}.{signal}")
            ratio = np.max(np.abs(b - a) / (atol + rtol * np.abs(a)))
            if ratio > excess:
                worst, excess = f"{robot}.{signal}", ratio
    return worst, excess


def test_make_pass_then_fail_on_a_plant_parameter(tmp_path, capsys):
    scenario = user_scenario(tmp_path)
    status, out, _ = regress(capsys, scenario, "--update")
    assert status == 0 and out == [f"{scenario}: created the reference {tmp_path}/references/my_fleet/: "
                                   "24 signals, 51 rows every 0.1 s"]
    assert sorted(p.name for p in (tmp_path / "references" / "my_fleet").iterdir()) == [
        ".gitignore", "metadata.json", "scenario.toml", "signals.csv"]
    status, out, _ = regress(capsys, scenario)
    assert status == 0 and out == [f"{scenario}: OK, 24 signals match the reference within their tolerances, "
                                   "51 rows up to t = 5 s"]

    before = tmp_path / "before.toml"
    shutil.copy(scenario, before)
    change_left_plant(scenario)
    status, out, _ = regress(capsys, scenario)
    assert status == 1
    summary = out[0]
    m = re.fullmatch(rf"{re.escape(str(scenario))}: FAILED, (\d+) of 24 signals departed, likely because the "
                     r"scenario changed since the reference; worst: (\w+) of robot (\w+), (\S+) (\S+) at t = (\S+) s "
                     r"\((\S+)x its tolerance .*\), first departing at t = (\S+) s(; first departure of all .*)?",
                     summary)
    assert m, summary
    worst, excess = _worst_by_brute_force(before, scenario)
    assert f"{m[3]}.{m[2]}" == worst and m[3] == "left"
    assert float(m[7]) == pytest.approx(excess, rel=1e-2)
    assert 0 < int(m[1]) < 24
    assert out[1].startswith("  changed: the scenario changed since the reference was made (SHA-256 ")
    report = tmp_path / "references" / "my_fleet" / "report.txt"
    assert out[2] == f"  details: {report} (or run `lvca regress` with --verbose)"
    assert out[3] == f"  if the change is intended: `lvca regress {scenario} --update`"
    assert len(out) == 4  # no per-signal lines without --verbose
    text = report.read_text()
    assert summary in text and "+Kp_v = 50.0" in text  # the scenario's diff
    assert len(re.findall(r"^  \w+\.\w+: \d+ of 51 rows outside", text, re.M)) == int(m[1])

    status, out, _ = regress(capsys, scenario, "--verbose")
    assert status == 1 and out[0] == summary
    assert [line for line in out if re.match(r"  left\.x: \d+ of 51 rows", line)]


def test_update_reports_what_changed_then_passes(tmp_path, capsys):
    scenario = user_scenario(tmp_path)
    assert regress(capsys, scenario, "--update")[0] == 0
    change_left_plant(scenario, "Kp_v = 59.0")
    status, out, _ = regress(capsys, scenario, "--update")
    assert status == 0
    assert re.match(rf"{re.escape(str(scenario))}: updated .*/references/my_fleet/: \d+ of 24 signals changed, "
                    "likely because the scenario changed", out[0]), out[0]
    report = tmp_path / "references" / "my_fleet" / "report.txt"
    assert out[-1].startswith(f"  details: {report}") and out[0] in report.read_text()
    status, out, _ = regress(capsys, scenario)
    assert status == 0 and "OK" in out[0]


def test_tolerances_from_the_command_line_and_the_scenario(tmp_path, capsys):
    scenario = user_scenario(tmp_path)
    assert regress(capsys, scenario, "--update")[0] == 0
    signals = tmp_path / "references" / "my_fleet" / "signals.csv"
    lines = signals.read_text().splitlines()
    col = lines[0].split(",").index("left.x")
    for i in range(31, len(lines)):  # from t = 3 s on, 2e-5 m off
        row = lines[i].split(",")
        row[col] = repr(float(row[col]) + 2e-5)
        lines[i] = ",".join(row)
    signals.write_text("\n".join(lines) + "\n")

    status, out, _ = regress(capsys, scenario)
    assert status == 1
    assert ("1 of 24 signals departed, with the same scenario and FMUs (so lvca-cosim, fmpy, a compiler or the "
            "platform changed); worst: x of robot left, 2e-05 m at t = ") in out[0]
    assert "(20x its tolerance 1e-06 m), first departing at t = 3 s" in out[0]
    assert regress(capsys, scenario, "--tolerance", "left.x=3e-5")[0] == 0
    assert regress(capsys, scenario, "--tolerance", "x=1e-5")[0] == 1
    assert regress(capsys, scenario, "--tolerance", "x=1%")[0] == 0  # |x| >= 2.9 m there

    # in the scenario: the scenario changed, its results did not, so the check passes and says so
    scenario.write_text(scenario.read_text() + '\n[regress]\ntolerances = { "left.x" = "1e-5+0.1%" }\n')
    status, out, _ = regress(capsys, scenario)
    assert status == 0, out
    assert out[0].endswith("(the inputs changed, the results did not)")
    assert out[1].startswith("  changed: the scenario changed since the reference was made")
    assert regress(capsys, scenario, "--tolerance", "left.x=1e-5")[0] == 1  # the command line wins


def _rebuilt_unicycle(tmp: Path, edit) -> Path:
    """Our Unicycle FMU rebuilt from edited sources, as a silent rebuild would produce."""
    unzip = tmp / "unzip"
    with zipfile.ZipFile(build.fmu_path("Unicycle", 2)) as z:
        z.extractall(unzip)
    model = unzip / "sources" / "model.c"
    model.write_text(edit(model.read_text()))
    shutil.rmtree(unzip / "binaries")
    from fmpy.build import build_platform_binary

    build_platform_binary(str(unzip))
    out = tmp / "Unicycle.fmu"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(unzip.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(unzip).as_posix())
    return out


def test_a_changed_fmu_is_reported_as_such(tmp_path, capsys):
    scenario = user_scenario(tmp_path, plant="plant.fmu")
    assert regress(capsys, scenario, "--update")[0] == 0
    plant = tmp_path / "plant.fmu"

    with zipfile.ZipFile(plant, "a") as z:  # another file, the same behaviour
        z.writestr("documentation/note.txt", "repackaged")
    status, out, _ = regress(capsys, scenario)
    assert status == 0, out
    assert out[0].endswith("(the inputs changed, the results did not)")
    assert re.fullmatch(r"  changed: FMU plant\.fmu \(robot left\) changed: SHA-256 \w{12}\.\.\. -> \w{12}\.\.\.",
                        out[1]), out[1]

    assert "m->Kp_v = 60.0;" in (Path(build.__file__).parent / "Unicycle" / "model.c").read_text()
    slower = _rebuilt_unicycle(tmp_path / "build", lambda s: s.replace("m->Kp_v = 60.0;", "m->Kp_v = 50.0;"))
    shutil.copy(slower, plant)
    status, out, _ = regress(capsys, scenario)
    assert status == 1
    assert "signals departed, likely because FMU plant.fmu (robot left) changed; worst: " in out[0]
    assert "of robot left," in out[0]
    assert out[1].startswith("  changed: FMU plant.fmu (robot left) changed: SHA-256 ")


def test_a_missing_reference_says_the_command_that_makes_it(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    user_scenario(tmp_path)
    status, out, _ = regress(capsys, "my_fleet.toml")
    assert status == 1
    assert out == ["my_fleet.toml: no reference in references/my_fleet/; "
                   "create it with `lvca regress my_fleet.toml --update`"]

    status, out, _ = regress(capsys, "my_fleet.toml", "--reference", "elsewhere/refs")
    assert status == 1
    command = re.search(r"`(lvca regress .*)`", out[0])[1]
    assert command == "lvca regress my_fleet.toml --update --reference elsewhere/refs"
    assert main(shlex.split(command)[1:]) == 0
    capsys.readouterr()
    assert (tmp_path / "elsewhere" / "refs" / "signals.csv").is_file()
    assert regress(capsys, "my_fleet.toml", "--reference", "elsewhere/refs")[0] == 0


@pytest.mark.parametrize("args, message", [
    (["--tolerance", "v=abc"], "--tolerance: v = 'abc': must be ABS (in the signal's unit), REL% or ABS+REL%"),
    (["--tolerance", "vv=1e-6"], "--tolerance: vv = '1e-6': 'vv' is not a signal; did you mean 'v'?"),
    (["--tolerance", "bob.x=1e-6"], "--tolerance: bob.x = '1e-6': no robot 'bob' in the scenario; "
                                    "the robots are left, right"),
    (["--tolerance", "1e-6"], "command line: --tolerance = '1e-6': must be SIGNAL=TOLERANCE"),
])
def test_bad_tolerance_exits_2(tmp_path, capsys, args, message):
    status, out, err = regress(capsys, user_scenario(tmp_path), *args)
    assert status == 2 and out == []
    assert message in err


def test_bad_input_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, _, err = regress(capsys, "circle6")
    assert status == 2 and "'circle6' is neither a scenario file (SCENARIO.toml) nor a built-in case; the cases" in err
    scenario = user_scenario(tmp_path)
    status, _, err = regress(capsys, "my_fleet")
    assert status == 2 and "did you mean 'my_fleet.toml'?" in err
    scenario.write_text(scenario.read_text() + "\n[regress]\ntolerances = { force = \"1e-4+0.1\" }\n")
    status, _, err = regress(capsys, scenario)
    assert status == 2 and f"{scenario}: regress.tolerances.force = '1e-4+0.1': must be ABS" in err
    status, _, err = regress(capsys, tmp_path / "none.toml")
    assert status == 2 and "cannot read the scenario" in err
    other = user_scenario(tmp_path, name="other")
    status, _, err = regress(capsys, scenario, other, "--reference", tmp_path)
    assert status == 2 and "--reference names the folder of one scenario" in err


def test_builtin_case_by_name(capsys):
    status, out, _ = regress(capsys, "scripted_head_on")
    assert status == 0 and out[0].startswith("scripted_head_on: OK, 24 signals match the reference")


def test_a_run_that_stops_exits_1_and_keeps_the_reference(tmp_path, capsys):
    scenario = user_scenario(tmp_path)
    assert regress(capsys, scenario, "--update")[0] == 0
    before = (tmp_path / "references" / "my_fleet" / "signals.csv").read_bytes()
    change_left_plant(scenario, "h_int = -1.0")  # the FMU refuses it when the run starts
    for args in ([], ["--update"]):
        status, out, _ = regress(capsys, scenario, *args)
        assert status == 1
        assert out[0].startswith(f"{scenario}: FAILED, the run stopped: FMUError: robot 'left'") and "h_int" in out[0]
    assert (tmp_path / "references" / "my_fleet" / "signals.csv").read_bytes() == before


def test_an_unreadable_reference_is_named_and_remade(tmp_path, capsys):
    scenario = user_scenario(tmp_path)
    assert regress(capsys, scenario, "--update")[0] == 0
    (tmp_path / "references" / "my_fleet" / "metadata.json").write_text("{ cut short")
    status, out, _ = regress(capsys, scenario)
    assert status == 1
    assert out == [f"{scenario}: FAILED, the reference in {tmp_path}/references/my_fleet/ cannot be read "
                   "(JSONDecodeError: Expecting property name enclosed in double quotes: line 1 column 3 (char 2)); "
                   f"remake it with `lvca regress {scenario} --update`"]
    status, out, _ = regress(capsys, scenario, "--update")
    assert status == 0 and out[0].startswith(f"{scenario}: replaced the unreadable reference ")
    assert regress(capsys, scenario)[0] == 0
