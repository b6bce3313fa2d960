"""`lvca export SCENARIO --ssp OUT.ssp` (orchestrator.ssp): the package's contents, and its
runs in ecospy (FMI 2.0 and 3.0) and libcosimpy (FMI 2.0) against `lvca run` on the same
commands.

The relation under test (orchestrator/ssp.py's docstring): the tools step the LVCA FMU in
parallel with the plants, so v_new reaches a plant one step late, and the command table
delays omega_ref by the same step. The package's plant outputs then equal those of
`lvca run` with ``delay = h`` bit for bit (libcosimpy: when h is exact in its nanosecond
clock), and the LVCA FMU's v_new and force equal that run's v_filter and force.
"""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from models import build
from orchestrator.cli import main
from orchestrator.run import read_signals
from orchestrator.ssp import PARAMETER_SET, ExportError, export_ssp
from tests._build_memo import memoize_build_target
from tests._foreign_fmus import SKID_PORTS, skidbot

HEAD_ON = Path(__file__).resolve().parent.parent / "scenarios" / "scripted_head_on.toml"
T_END = 8.0  # s: the pair meets and LVCA cuts both commands from about 2.5 s on
PLANT = ("x", "y", "theta", "v")
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


@pytest.fixture(scope="module", autouse=True)
def one_compile_per_fmu(build_memo_dir):
    """Each export compiles its LVCA FMU and command table anew; the same ones are compiled once
    per session here (tests/_build_memo.py: the builds are reproducible, so nothing else changes)."""
    with pytest.MonkeyPatch.context() as patch:
        yield memoize_build_target(patch, build_memo_dir)


def head_on(tmp: Path, plant_version: int) -> Path:
    """The scripted head-on pair with both plants in one FMI version (absolute paths)."""
    build.ensure_built(quiet=True)
    text = re.sub(r'fmu = "[^"]*"', f'fmu = "{build.fmu_path("Unicycle", plant_version).as_posix()}"',
                  HEAD_ON.read_text())
    path = tmp / f"head_on_fmi{plant_version}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    """Build a case once per (plant FMI version, h): the scenario, its run (the commands),
    that run replayed with delay = h (the reference), and the package."""
    cache: dict[tuple[int, float, int], dict] = {}

    def make(plant_version: int, h: float, fmi_version: int) -> dict:
        key = (plant_version, h, fmi_version)
        if key not in cache:
            tmp = tmp_path_factory.mktemp(f"ssp_{plant_version}_{fmi_version}")
            scenario = head_on(tmp, plant_version)
            run = tmp / "run"
            assert main(["run", str(scenario), "--out", str(run), "--step", repr(h),
                         "--t-end", repr(T_END), "--quiet"]) == 0
            replay = (run / "replay.toml").read_text()
            assert "\ndelay = 0.0\n" in replay
            delayed = run / "replay_delay.toml"  # beside commands/, which it names relatively
            delayed.write_text(replay.replace("\ndelay = 0.0\n", f"\ndelay = {h!r}\n"))
            assert main(["run", str(delayed), "--out", str(tmp / "delayed"), "--quiet"]) == 0
            ssp = tmp / "head_on.ssp"
            assert main(["export", str(scenario), "--ssp", str(ssp), "--commands", str(run),
                         "--fmi-version", str(fmi_version), "--step", repr(h), "--t-end", repr(T_END)]) == 0
            cache[key] = {"ssp": ssp, "h": h, "n": round(T_END / h), "robots": ("left", "right"),
                          "run": read_signals(run), "delayed": read_signals(tmp / "delayed")}
        return cache[key]

    return make


# ---- the package ---------------------------------------------------------------------------

def test_package_holds_the_plants_the_filter_the_commands_and_the_bindings(case):
    c = case(2, 0.01, 2)
    with zipfile.ZipFile(c["ssp"]) as zf:
        assert sorted(zf.namelist()) == ["SystemStructure.ssd", "resources/LVCA.fmu",
                                         "resources/OperatorCommands.fmu", "resources/Unicycle.fmu"]
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    assert root.tag == f"{SSD}SystemStructureDescription" and root.get("version") == "1.0"
    components = {e.get("name"): e for e in root.iter(f"{SSD}Component")}
    assert set(components) == {"left", "right", "lvca", "operators"}
    assert components["left"].get("source") == "resources/Unicycle.fmu"

    def bound(name):
        sets = list(components[name].iter(f"{SSV}ParameterSet"))
        assert [s.get("name") for s in sets] == [PARAMETER_SET]
        return {p.get("name"): float(p[0].get("value")) for p in sets[0].iter(f"{SSV}Parameter")}

    assert bound("right") == {"x0": 3.0, "y0": 0.1, "theta0": 3.141592653589793}
    assert bound("lvca") == {"tau": 5.0, "k_v": 25.0, "robot1.radius": 0.5, "robot1.v_max": 0.5,
                             "robot2.radius": 0.5, "robot2.v_max": 0.5}
    connections = {(e.get("startElement"), e.get("startConnector"), e.get("endElement"), e.get("endConnector"))
                   for e in root.iter(f"{SSD}Connection")}
    assert len(connections) == 2 * 7
    assert ("right", "theta", "lvca", "robot2.theta") in connections
    assert ("lvca", "robot1.v_new", "left", "v_ref") in connections
    assert ("operators", "robot2.omega_ref", "right", "omega_ref") in connections
    assert ("operators", "robot1.v_ref", "lvca", "robot1.v_ref") in connections


def test_export_refuses_what_it_cannot_carry(tmp_path):
    scenario = head_on(tmp_path, 2)
    with pytest.raises(ExportError, match="--commands RUN_DIR"):
        export_ssp(scenario, tmp_path / "a.ssp")
    with pytest.raises(ExportError, match=r"has no left\.csv, right\.csv"):
        export_ssp(scenario, tmp_path / "a.ssp", commands=tmp_path)
    orca = tmp_path / "orca.toml"
    orca.write_text(scenario.read_text().replace("[filter]\n", '[filter]\nmethod = "orca"\n'))
    with pytest.raises(ExportError, match="only method"):
        export_ssp(orca, tmp_path / "a.ssp", commands=tmp_path)
    delayed = tmp_path / "delayed.toml"
    delayed.write_text(scenario.read_text().replace("start_delay = 1.0\n", "start_delay = 1.0\ndelay = 0.02\n"))
    with pytest.raises(ExportError, match="no transport delay"):
        export_ssp(delayed, tmp_path / "a.ssp", commands=tmp_path)
    linked = tmp_path / "linked.toml"
    text = scenario.read_text()
    i = text.rindex("[[robots]]")  # only the last robot gets a link
    linked.write_text(text[:i] + "[[robots]]\ndelays = { feedback = { delay = 0.05 } }" + text[i + len("[[robots]]"):])
    with pytest.raises(ExportError, match=r"robot\(s\) \['\w+'\] have network delays"):
        export_ssp(linked, tmp_path / "a.ssp", commands=tmp_path)
    assert main(["export", str(scenario), "--ssp", str(tmp_path / "a.ssp")]) == 2
    assert not (tmp_path / "a.ssp").exists()


# ---- the tools -------------------------------------------------------------------------------

def ecospy_run(c: dict, parameter_set: str | None = PARAMETER_SET) -> dict[str, np.ndarray]:
    """Every plant output and the filter's outputs at t_k, k = 0..n, as ecospy shows them."""
    from orchestrator.ssp import load_ecospy

    try:
        ecospy = load_ecospy()
    except ImportError as error:
        pytest.skip(f"ecospy cannot be loaded: {error}")
    names = [f"{r}.{s}" for r in c["robots"] for s in PLANT]
    names += [f"lvca.robot{i}.{s}" for i in range(1, len(c["robots"]) + 1) for s in ("v_new", "force")]
    rows = []
    with ecospy.EcosSimulation(step_size=c["h"], ssp_path=str(c["ssp"])) as sim:
        sim.init(parameter_set=parameter_set)
        for k in range(c["n"] + 1):
            rows.append([sim.get_time()] + [sim.get_real(n.replace(".", "::", 1)) for n in names])
            if k < c["n"]:
                sim.step(1)
        sim.terminate()
    data = np.array(rows)
    return {"time": data[:, 0]} | {n: data[:, j + 1] for j, n in enumerate(names)}


def libcosimpy_run(c: dict) -> dict[str, np.ndarray]:
    """The same at t_k, k = 1..n, as libcosimpy's last-value observer shows them after each step."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    step_ns = round(c["h"] * 1e9)
    execution = CosimExecution.from_ssp_file(ssp_path=str(c["ssp"]), step_size=step_ns)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    names = [(r, s) for r in c["robots"] for s in PLANT]
    names += [("lvca", f"robot{i}.{s}") for i in range(1, len(c["robots"]) + 1) for s in ("v_new", "force")]
    refs = []
    for slave, variable in names:
        refs.append(next(v.reference for v in execution.slave_variables(index[slave])
                         if v.name.decode() == variable))
    rows = []
    for _ in range(c["n"]):
        assert execution.step(1)
        rows.append([execution.status().current_time * 1e-9]
                    + [observer.last_real_values(index[s], [r])[0] for (s, _), r in zip(names, refs)])
    data = np.array(rows)
    return {"time": data[:, 0]} | {f"{s}.{v}": data[:, j + 1] for j, (s, v) in enumerate(names)}


def assert_plants_equal(tool: dict, run: dict, rows: slice, atol: float = 0.0, robots=("left", "right")):
    for name in (f"{r}.{s}" for r in robots for s in PLANT):
        expected = run[name][rows]
        if atol == 0.0:
            assert np.array_equal(tool[name], expected), name
        else:
            np.testing.assert_allclose(tool[name], expected, rtol=0, atol=atol, err_msg=name)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_ecospy_equals_lvca_run_with_a_one_step_delay(case, fmi_version):
    c = case(fmi_version, 0.01, fmi_version)  # plants and the package's own FMUs in one version
    tool = ecospy_run(c)
    run, delayed = c["run"], c["delayed"]
    np.testing.assert_allclose(tool["time"], run["time"], rtol=0, atol=1e-9)
    assert_plants_equal(tool, delayed, slice(None))
    # ecospy shows the filter's outputs for the inputs it just passed on: those of the
    # delayed run's filter at the same t_k (which its plant receives at t_k+1)
    for i, robot in ((1, "left"), (2, "right")):
        assert np.array_equal(tool[f"lvca.robot{i}.v_new"], delayed[f"{robot}.v_filter"])
        assert np.array_equal(tool[f"lvca.robot{i}.force"], delayed[f"{robot}.force"])
        assert np.array_equal(delayed[f"{robot}.v_new"][1:], delayed[f"{robot}.v_filter"][:-1])
    assert np.abs(tool["lvca.robot1.force"]).max() > 1.0  # the filter did cut
    # the delay is real: the run without it differs
    assert not np.array_equal(tool["left.x"], run["left.x"])
    # the commands are those of the original run: open loop, the same v_ref in both runs
    assert np.array_equal(run["left.v_ref"], delayed["left.v_ref"])


def test_ecospy_without_the_parameter_set_leaves_the_robots_at_the_origin(case):
    """Why the set's name is documented: ecospy applies no parameters unless asked."""
    c = case(2, 0.01, 2)
    tool = ecospy_run(c, parameter_set=None)
    assert tool["right.x"][0] == 0.0 and c["delayed"]["right.x"][0] == 3.0


def test_libcosimpy_equals_lvca_run_with_a_one_step_delay(case):
    """h = 2^-7 s is exact both in binary and in libcosim's nanosecond clock: bit for bit."""
    c = case(2, 0.0078125, 2)
    tool = libcosimpy_run(c)
    k = np.arange(1, c["n"] + 1)
    np.testing.assert_allclose(tool["time"], c["delayed"]["time"][k], rtol=0, atol=1e-9)
    assert_plants_equal(tool, c["delayed"], k)
    # the observer reads the filter before the inputs of t_k reach it: its outputs of t_k-1
    for i, robot in ((1, "left"), (2, "right")):
        assert np.array_equal(tool[f"lvca.robot{i}.v_new"], c["delayed"][f"{robot}.v_filter"][k - 1])
        assert np.array_equal(tool[f"lvca.robot{i}.force"], c["delayed"][f"{robot}.force"][k - 1])
    assert np.abs(tool["lvca.robot2.force"]).max() > 1.0


def test_libcosimpy_at_h_0_01_is_within_rounding(case):
    """At h = 0.01 s libcosim's nanosecond clock hands the plants step sizes and times that
    differ from k h in the last bits: the same trajectories to 1e-12 m, not bit for bit."""
    c = case(2, 0.01, 2)
    tool = libcosimpy_run(c)
    assert_plants_equal(tool, c["delayed"], np.arange(1, c["n"] + 1), atol=1e-12)


def test_ecospy_converts_the_units_of_a_mixed_fleet(tmp_path):
    """KinematicLag plants in km/h and deg: the package converts on the connections
    (ssc:LinearTransformation), as the orchestrator's port scales do."""
    scenario = HEAD_ON.parent / "mixed_fleet.toml"
    run = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(run), "--t-end", "6", "--quiet"]) == 0
    delayed = run / "replay_delay.toml"
    delayed.write_text((run / "replay.toml").read_text().replace("\ndelay = 0.0\n", "\ndelay = 0.01\n"))
    assert main(["run", str(delayed), "--out", str(tmp_path / "delayed"), "--quiet"]) == 0
    ssp = tmp_path / "mixed.ssp"
    assert main(["export", str(scenario), "--ssp", str(ssp), "--commands", str(run), "--t-end", "6"]) == 0
    with zipfile.ZipFile(ssp) as zf:
        ssd = zf.read("SystemStructure.ssd").decode()
    assert 'endConnector="speed_cmd">\n        <ssc:LinearTransformation factor="3.5999999999999996"' in ssd
    c = {"ssp": ssp, "h": 0.01, "n": 600, "robots": ()}
    from orchestrator.ssp import load_ecospy

    try:
        ecospy = load_ecospy()
    except ImportError as error:
        pytest.skip(f"ecospy cannot be loaded: {error}")
    reference = read_signals(tmp_path / "delayed")
    rows = []
    with ecospy.EcosSimulation(step_size=c["h"], ssp_path=str(ssp)) as sim:
        sim.init(parameter_set=PARAMETER_SET)
        for k in range(c["n"] + 1):
            rows.append([sim.get_real(n) for n in ("robot2::pos_x", "robot2::pos_y", "lvca::robot2.theta",
                                                   "lvca::robot2.v", "robot1::x")])
            if k < c["n"]:
                sim.step(1)
        sim.terminate()
    rows = np.array(rows)
    assert abs(rows[-1, 0] - rows[0, 0]) > 0.5  # robot2 (a KinematicLag) did move
    np.testing.assert_allclose(rows[:, 0], reference["robot2.x"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[:, 1], reference["robot2.y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[:, 2], reference["robot2.theta"], rtol=0, atol=1e-12)  # deg -> rad
    np.testing.assert_allclose(rows[:, 3], reference["robot2.v"], rtol=0, atol=1e-12)  # km/h -> m/s
    assert np.array_equal(rows[:, 4], reference["robot1.x"])


def test_an_infinite_horizon_reaches_both_tools(tmp_path, capfd):
    """tau = inf is written as DBL_MAX, which libcosim parses (it refuses "INF") and the LVCA
    FMU reads as inf."""
    scenario = head_on(tmp_path, 2)
    scenario.write_text(scenario.read_text().replace("tau = 5.0", "tau = inf"))
    run = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(run), "--t-end", "1", "--quiet"]) == 0
    ssp = tmp_path / "inf.ssp"
    assert main(["export", str(scenario), "--ssp", str(ssp), "--commands", str(run), "--t-end", "1"]) == 0
    assert "warning" not in capfd.readouterr().err  # FMI 2.0 plants, no obstacles: nothing to warn of
    c = {"ssp": ssp, "h": 0.01, "n": 2, "robots": ("left", "right")}
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    execution = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=10_000_000)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    tau = next(v.reference for v in execution.slave_variables(index["lvca"]) if v.name.decode() == "tau")
    assert execution.step(1)
    assert observer.last_real_values(index["lvca"], [tau]) == [float("inf")]
    from orchestrator.ssp import load_ecospy

    ecospy = load_ecospy()
    with ecospy.EcosSimulation(step_size=c["h"], ssp_path=str(ssp)) as sim:
        sim.init(parameter_set=PARAMETER_SET)
        assert sim.get_real("lvca::tau") == float("inf")
        sim.terminate()


def test_exported_commands_of_a_live_replay_are_not_held_by_the_start_delay(tmp_path):
    """A live run's replay marks its live robots delayed = false: the SSP's command table must
    carry their commands from t = 0, as `lvca run replay.toml` sends them."""
    from orchestrator import load_scenario
    from orchestrator.ssp import _commands

    (tmp_path / "c.csv").write_text("time,v_ref,omega_ref\n0.0,0.25,0.1\n")
    robots = ""
    for name, x, delayed in (("held", -2.0, "true"), ("live", 2.0, "false")):
        robots += (f'[[robots]]\nname = "{name}"\nfmu = "{{fmus}}/2.0/Unicycle.fmu"\n'
                   f"[robots.parameters]\nx0 = {x}\n"
                   f'[robots.operator]\ntype = "recorded"\nfile = "c.csv"\ndelayed = {delayed}\n\n')
    (tmp_path / "s.toml").write_text(f'name = "s"\nh = 0.1\nt_end = 1.0\nstart_delay = 0.5\n\n{robots}')
    v_ref, omega_ref = _commands(load_scenario(tmp_path / "s.toml"), None)
    assert v_ref[0] == [0.0] * 5 + [0.25] * 6 and omega_ref[0] == [0.0] * 5 + [0.1] * 6
    assert v_ref[1] == [0.25] * 11 and omega_ref[1] == [0.1] * 11


# ---- a foreign FMI 3.0 plant through the command line (issue 23) ------------------------------

def skid_scenario(folder: Path, *, extra: str = "") -> Path:
    """SkidBot (tests/_foreign_fmus.py: FMI 3.0, km/h and deg, init_x) driving +x on recorded
    commands toward x = 1 m, and a Unicycle (FMI 2.0) parked out of the way; ``extra`` is
    appended (obstacles, an arena)."""
    skidbot(folder / "SkidBot.fmu")
    (folder / "cmds.csv").write_text("time,v_ref,omega_ref\n0.0,0.4,0.0\n")
    (folder / "parked.csv").write_text("time,v_ref,omega_ref\n0.0,0.0,0.0\n")
    path = folder / "skid.toml"
    path.write_text('name = "skid"\nh = 0.01\nt_end = 6.0\nstart_delay = 0.2\n\n'
                    '[filter]\nvariant = "paper"\n\n'
                    '[[robots]]\nname = "skid"\nfmu = "SkidBot.fmu"\n[robots.parameters]\ninit_x = -1.5\n'
                    f'[robots.ports]\n{SKID_PORTS}\n[robots.operator]\ntype = "recorded"\nfile = "cmds.csv"\n\n'
                    '[[robots]]\nname = "uni"\nfmu = "{fmus}/2.0/Unicycle.fmu"\n'
                    '[robots.parameters]\nx0 = -1.5\ny0 = 3.0\n'
                    f'[robots.operator]\ntype = "recorded"\nfile = "parked.csv"\n{extra}')
    return path


def libcosim_loads(ssp: Path) -> bool:
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    try:
        CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=10_000_000)
    except AssertionError:  # libcosimpy's way of saying the execution could not be made
        return False
    return True


def test_export_warns_of_an_fmi3_plant_libcosim_cannot_load(tmp_path, capfd, case):
    scenario = skid_scenario(tmp_path)
    ssp = tmp_path / "skid.ssp"
    assert main(["export", str(scenario), "--ssp", str(ssp)]) == 0
    err = capfd.readouterr().err
    [warning] = [line for line in err.splitlines() if line.startswith("lvca export: warning:")]
    assert "robot(s) 'skid'" in warning and "'uni'" not in warning
    assert str(tmp_path / "SkidBot.fmu") in warning and "FMI 3.0" in warning
    assert "libcosim" in warning and "FMI 2.0 build of the plant" in warning and "ecospy" in warning
    # the warning tells the truth: libcosim refuses this package, and loads one of FMI 2.0 plants
    # (whose export warns of nothing: test_an_infinite_horizon_reaches_both_tools)
    assert not libcosim_loads(ssp)
    assert libcosim_loads(case(2, 0.01, 2)["ssp"])


@pytest.mark.parametrize("filter_table, key", [('method = "orca"', "filter.method = 'orca'"),
                                               ("enabled = false", "filter.method = 'none'"),
                                               ('variant = "cautious"', "filter.variant = 'cautious'")])
def test_export_refuses_a_filter_the_lvca_fmu_does_not_implement(tmp_path, capfd, monkeypatch, filter_table, key):
    """Any variant the loader accepts but models/LVCA does not implement is refused, not exported
    as the paper's filter (``cautious`` stands for a variant added to the loader only)."""
    monkeypatch.setattr("orchestrator.scenario.load.FILTER_VARIANTS", ("safe", "paper", "cautious"))
    scenario = skid_scenario(tmp_path)
    scenario.write_text(scenario.read_text().replace('[filter]\nvariant = "paper"\n', f"[filter]\n{filter_table}\n"))
    ssp = tmp_path / "skid.ssp"
    assert main(["export", str(scenario), "--ssp", str(ssp)]) == 2
    err = capfd.readouterr().err
    assert f"lvca export: {scenario}: {key}" in err
    assert 'implements method = "lvca" with variant = "paper" or "safe"' in err
    assert not ssp.exists()


OBSTACLES = ('\n[arena]\nx = [-3.0, 3.0]\ny = [-1.0, 4.0]\nwalls = true\n'
             '\n[[obstacles]]\nname = "pillar"\ncenter = [1.2, 0.0]\nradius = 0.3\n')


def test_the_package_carries_obstacles_and_walls_or_leaves_them_out_loudly(tmp_path, capfd):
    """Obstacles and arena walls go into the LVCA FMU's parameters: the package of a foreign FMI 3.0
    plant runs in ecospy as `lvca run` of the scenario with them (delay = h, see the module
    docstring), bit for bit; with --without-obstacles, with a warning, as the run without them."""
    scenario = skid_scenario(tmp_path, extra=OBSTACLES)
    ssp, left_out = tmp_path / "skid.ssp", tmp_path / "without.ssp"
    assert main(["export", str(scenario), "--ssp", str(ssp)]) == 0
    err = capfd.readouterr().err
    assert "obstacle" not in err and "FMI 3.0" in err  # only the plant's warning
    ssd = zipfile.ZipFile(ssp).read("SystemStructure.ssd").decode()
    # the pillar, then the arena's four walls (left, right, bottom, top), as lvca.Obstacles orders them
    for name, value in (("n_circles", 1.0), ("n_segments", 4.0), ("circle1.cx", 1.2), ("circle1.r", 0.3),
                        ("segment1.ax", -3.0), ("segment4.by", 4.0)):
        assert f'<ssv:Parameter name="{name}"><ssv:Real value="{value!r}"/>' in ssd, name
    assert main(["export", str(scenario), "--ssp", str(left_out), "--without-obstacles"]) == 0
    err = capfd.readouterr().err
    assert "lvca export: warning: " + str(scenario) + ": 5 obstacle(s) or wall(s) ('pillar', 'arena.left'" in err
    assert "--without-obstacles leaves them out" in err and "not of this one" in err and "FMI 3.0" in err
    assert "n_circles" not in zipfile.ZipFile(left_out).read("SystemStructure.ssd").decode()

    text = scenario.read_text().replace("start_delay = 0.2\n", "start_delay = 0.2\ndelay = 0.01\n")
    with_pillar, without = tmp_path / "with.toml", tmp_path / "without.toml"
    with_pillar.write_text(text)
    without.write_text(text.replace(OBSTACLES, ""))
    for path in (with_pillar, without):
        assert main(["run", str(path), "--out", str(tmp_path / path.stem), "--quiet"]) == 0
    runs = {p.stem: read_signals(tmp_path / p.stem) for p in (with_pillar, without)}
    from orchestrator.ssp import load_ecospy

    try:
        ecospy = load_ecospy()
    except ImportError as error:
        pytest.skip(f"ecospy cannot be loaded: {error}")
    names = ("skid::px", "lvca::robot1.x", "lvca::robot1.v_new", "uni::x", "lvca::robot2.v_new")
    tools = {}
    for path in (ssp, left_out):
        rows = []
        with ecospy.EcosSimulation(step_size=0.01, ssp_path=str(path)) as sim:
            sim.init(parameter_set=PARAMETER_SET)
            for k in range(601):
                rows.append([sim.get_real(name) for name in names])
                if k < 600:
                    sim.step(1)
            sim.terminate()
        tools[path.stem] = dict(zip(names, np.array(rows).T))
    for stem, run in (("skid", runs["with"]), ("without", runs["without"])):
        tool = tools[stem]
        # SkidBot's px (its own name) in its units, converted on the way to the filter
        assert np.array_equal(tool["lvca::robot1.x"], run["skid.x"]), stem
        assert np.array_equal(tool["lvca::robot1.v_new"], run["skid.v_filter"]), stem
        assert np.array_equal(tool["uni::x"], run["uni.x"]) and np.array_equal(tool["lvca::robot2.v_new"],
                                                                                run["uni.v_filter"])
    assert runs["with"]["skid.x"][-1] < 1.2 - 0.3 - 0.3  # lvca run: the footprint stays off the pillar
    assert runs["without"]["skid.x"][-1] - runs["with"]["skid.x"][-1] > 0.5  # m: the pillar matters


#: The shipped obstacle scenarios, cut to where LVCA has cut for the obstacles (s), at h = 2^-7 s
#: (exact in libcosim's nanosecond clock too); corridor_pillar gets a start delay (v_ref = 0 at t = 0).
#: The package without its obstacles is off by 0.20 m at 10 s in corridor_pillar, and by 0.43 m
#: at 6 s in room_walls (8 robots, the costliest to run)
OBSTACLE_SCENARIOS = {"corridor_pillar": 10.0, "room_walls": 6.0}
H_EXACT = 0.0078125


@pytest.fixture(scope="module")
def obstacle_case(tmp_path_factory):
    """A shipped obstacle scenario: its run (the commands), that run replayed with delay = h (the
    reference), its package with the obstacles and one without them (FMI 2.0), and one in FMI 3.0."""
    cache: dict[str, dict] = {}

    def make(name: str) -> dict:
        if name not in cache:
            tmp = tmp_path_factory.mktemp(f"ssp_{name}")
            t_end = OBSTACLE_SCENARIOS[name]
            text = (HEAD_ON.parent / f"{name}.toml").read_text()
            if "\nstart_delay" not in text:
                text = text.replace("\nt_end = ", "\nstart_delay = 0.5\nt_end = ", 1)
            scenario = tmp / f"{name}.toml"
            scenario.write_text(text)
            run = tmp / "run"
            common = ["--step", repr(H_EXACT), "--t-end", repr(t_end)]
            assert main(["run", str(scenario), "--out", str(run), "--quiet", *common]) == 0
            replay = (run / "replay.toml").read_text()
            assert "\ndelay = 0.0\n" in replay and "[[obstacles]]" in replay
            delayed = run / "replay_delay.toml"
            delayed.write_text(replay.replace("\ndelay = 0.0\n", f"\ndelay = {H_EXACT!r}\n"))
            assert main(["run", str(delayed), "--out", str(tmp / "delayed"), "--quiet"]) == 0
            packages = {}
            for key, extra in (("fmi2", []), ("fmi3", ["--fmi-version", "3"]), ("without", ["--without-obstacles"])):
                packages[key] = tmp / f"{key}.ssp"
                assert main(["export", str(scenario), "--ssp", str(packages[key]), "--commands", str(run),
                             *common, *extra]) == 0
            delayed_signals = read_signals(tmp / "delayed")
            robots = tuple(dict.fromkeys(k.split(".")[0] for k in delayed_signals if k.endswith(".v_filter")))
            cache[name] = {"h": H_EXACT, "n": round(t_end / H_EXACT), "robots": robots, "packages": packages,
                           "delayed": delayed_signals}
        return cache[name]

    return make


@pytest.mark.parametrize("name", list(OBSTACLE_SCENARIOS))
def test_ecospy_and_libcosimpy_equal_lvca_run_on_the_obstacle_scenarios(obstacle_case, name):
    """corridor_pillar (a pillar between two walls) and room_walls (8 robots, a pillar, the arena's
    walls): ecospy (FMI 2.0 and 3.0) and libcosimpy give `lvca run`'s positions with delay = h bit
    for bit; the package without its obstacles is metres off."""
    c = obstacle_case(name)
    robots, delayed, everything = c["robots"], c["delayed"], slice(None)
    assert len(robots) == {"corridor_pillar": 1, "room_walls": 8}[name]
    for key in ("fmi2", "fmi3"):
        tool = ecospy_run(c | {"ssp": c["packages"][key]})
        assert_plants_equal(tool, delayed, everything, robots=robots)
        for i, robot in enumerate(robots, start=1):
            assert np.array_equal(tool[f"lvca.robot{i}.v_new"], delayed[f"{robot}.v_filter"]), (key, robot)
    k = np.arange(1, c["n"] + 1)
    assert_plants_equal(libcosimpy_run(c | {"ssp": c["packages"]["fmi2"]}), delayed, k, robots=robots)
    left_out = ecospy_run(c | {"ssp": c["packages"]["without"]})
    off = max(np.hypot(left_out[f"{r}.x"] - delayed[f"{r}.x"], left_out[f"{r}.y"] - delayed[f"{r}.y"]).max()
              for r in robots)
    assert off > 0.2, off  # m: the obstacles do matter in these runs


def test_the_safe_variant_carries_the_obstacles_too(tmp_path):
    """filter.variant = "safe" with the pillar and the arena's walls, on the foreign FMI 3.0 plant:
    the package in ecospy equals `lvca run` with delay = h and braking delays h longer (the
    module docstring), bit for bit, and the safe pass kept the footprint off the pillar."""
    import json

    def analysis(path: Path, delay: float) -> str:
        model = {"lag_s": 0.3, "decel_m_s2": 1.0, "delay_s": delay, "creep_m_s": 0.0}
        path.write_text(json.dumps({"robots": {r: {"braking": {"model": model}} for r in ("skid", "uni")}}))
        return path.as_posix()

    scenario = skid_scenario(tmp_path, extra=OBSTACLES)
    text = scenario.read_text().replace('[filter]\nvariant = "paper"\n',
                                        f'[filter]\nvariant = "safe"\nbraking = "{analysis(tmp_path / "a.json", 0.0)}"\n')
    assert 'variant = "safe"' in text
    scenario.write_text(text)
    run, ssp = tmp_path / "run", tmp_path / "safe.ssp"
    assert main(["run", str(scenario), "--out", str(run), "--quiet"]) == 0
    assert main(["export", str(scenario), "--ssp", str(ssp), "--commands", str(run)]) == 0
    replay = (run / "replay.toml").read_text().replace("\ndelay = 0.0\n", "\ndelay = 0.01\n")
    replay = re.sub(r'braking = "[^"]*"', f'braking = "{analysis(tmp_path / "a_delayed.json", 0.01)}"', replay)
    (run / "replay_delay.toml").write_text(replay)
    assert main(["run", str(run / "replay_delay.toml"), "--out", str(tmp_path / "delayed"), "--quiet"]) == 0
    delayed = read_signals(tmp_path / "delayed")
    from orchestrator.ssp import load_ecospy

    try:
        ecospy = load_ecospy()
    except ImportError as error:
        pytest.skip(f"ecospy cannot be loaded: {error}")
    names = ("lvca::robot1.x", "lvca::robot1.y", "lvca::robot1.v_new", "lvca::robot2.v_new")
    rows = []
    with ecospy.EcosSimulation(step_size=0.01, ssp_path=str(ssp)) as sim:
        sim.init(parameter_set=PARAMETER_SET)
        for k in range(601):
            rows.append([sim.get_real(name) for name in names])
            if k < 600:
                sim.step(1)
        sim.terminate()
    tool = dict(zip(names, np.array(rows).T))
    assert np.array_equal(tool["lvca::robot1.x"], delayed["skid.x"])
    assert np.array_equal(tool["lvca::robot1.y"], delayed["skid.y"])
    assert np.array_equal(tool["lvca::robot1.v_new"], delayed["skid.v_filter"])
    assert np.array_equal(tool["lvca::robot2.v_new"], delayed["uni.v_filter"])
    # it drove 1.3 m of the 2.3 m its commands ask for, and stopped off the pillar
    assert delayed["skid.x"][0] + 1.0 < delayed["skid.x"][-1] < 1.2 - 0.3 - 0.3


def test_more_obstacles_than_lvca_fmu_holds_get_a_build_with_room(tmp_path):
    """5 circles and a 12-gon's edges with the arena's 4 walls, past LVCA.fmu's capacity (4 circles,
    8 segments): the package's LVCA FMU is built for 5 and 16, and equals `lvca run` in ecospy."""
    from fmpy import read_model_description

    corners = [[round(1.2 + 0.35 * float(np.cos(a)), 12), round(0.35 * float(np.sin(a)), 12)]
               for a in np.arange(12) * np.pi / 6]
    extra = "\n[arena]\nx = [-3.0, 3.0]\ny = [-1.0, 4.0]\nwalls = true\n"
    extra += f'\n[[obstacles]]\nname = "dodecagon"\npoints = {corners}\n'
    extra += "".join(f'\n[[obstacles]]\nname = "post{k}"\ncenter = [{-2.5 + k}, 2.0]\nradius = 0.1\n' for k in range(5))
    scenario = skid_scenario(tmp_path, extra=extra)
    ssp = tmp_path / "many.ssp"
    assert main(["export", str(scenario), "--ssp", str(ssp)]) == 0
    with zipfile.ZipFile(ssp) as zf:
        (tmp_path / "LVCA.fmu").write_bytes(zf.read("resources/LVCA.fmu"))
        ssd = zf.read("SystemStructure.ssd").decode()
    names = {v.name for v in read_model_description(str(tmp_path / "LVCA.fmu")).modelVariables}
    assert {"circle5.r", "segment16.by"} <= names and not {"circle6.cx", "segment17.ax"} & names
    assert '"n_circles"><ssv:Real value="5.0"' in ssd and '"n_segments"><ssv:Real value="16.0"' in ssd

    scenario.write_text(scenario.read_text().replace("start_delay = 0.2\n", "start_delay = 0.2\ndelay = 0.01\n"))
    assert main(["run", str(scenario), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    run = read_signals(tmp_path / "run")
    from orchestrator.ssp import load_ecospy

    try:
        ecospy = load_ecospy()
    except ImportError as error:
        pytest.skip(f"ecospy cannot be loaded: {error}")
    xs, v_new = [], []
    with ecospy.EcosSimulation(step_size=0.01, ssp_path=str(ssp)) as sim:
        sim.init(parameter_set=PARAMETER_SET)
        for k in range(601):
            xs.append(sim.get_real("lvca::robot1.x"))
            v_new.append(sim.get_real("lvca::robot1.v_new"))
            if k < 600:
                sim.step(1)
        sim.terminate()
    assert np.array_equal(xs, run["skid.x"]) and np.array_equal(v_new, run["skid.v_filter"])
    assert run["skid.x"][-1] < 1.2 - 0.35 - 0.3  # the footprint stays off the dodecagon
