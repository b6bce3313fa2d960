"""The LVCA filter FMU (models/LVCA, built by models.build): the same bits as
lvca.lvca_filter and lvca.haptic_force (variant = 0, the default) and as
lvca.lvca_filter_safe over stepped runs (variant = 1, the hold state advancing
at each doStep), a clean fmpy validation, a declared direct feedthrough, and
runs in fmpy, ecospy (FMI 2.0 and 3.0) and libcosimpy (FMI 2.0; its libcosim
has no FMI 3.0 loader)."""
from __future__ import annotations

import contextlib
import functools
import io
import math
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

import lvca
from lvca import _kernel, haptic_force, lvca_filter
import models.lvca_fmu
from models import build
from models.lvca_fmu import KERNEL_DIR

FIELDS = ("x", "y", "theta", "v", "v_ref")
OTHER_N = 3  #: a second number of robots, built into a temporary folder


@pytest.fixture(scope="module")
def fmu_folder(tmp_path_factory) -> tuple[Path, str]:
    """``(folder, out)``: an FMU folder holding copies of the project's current FMUs (with their
    build stamps, which name the bytes, not the folder) where `python -m models.build --lvca-robots
    OTHER_N` (LVCA_FMU_DIR = folder) has built LVCA_<OTHER_N>.fmu, and what that printed. The
    module's other builds (a crowd, another capacity) go into it too."""
    build.ensure_built(quiet=True)
    folder = tmp_path_factory.mktemp("lvca_fmus")
    for target in build.targets():
        copy = folder / target.fmu.relative_to(build.output_dir())
        copy.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(target.fmu, copy)
        shutil.copyfile(target.stamp, copy.with_name(copy.name + ".sha256"))
    out = io.StringIO()
    with pytest.MonkeyPatch.context() as patch, contextlib.redirect_stdout(out):
        patch.setenv("LVCA_FMU_DIR", str(folder))
        assert build.main(["--lvca-robots", str(OTHER_N)]) == 0
    return folder, out.getvalue().replace(str(folder) + "/", "")


@pytest.fixture(scope="module")
def fmus(fmu_folder) -> dict[tuple[int, int], Path]:
    """``{(fmi_version, n_robots): FMU}`` for the default N (in fmus/) and OTHER_N (in a tmp dir)."""
    folder, _ = fmu_folder
    result = {(v, build.LVCA_DEFAULT_ROBOTS): build.lvca_fmu_path(v) for v in build.FMI_VERSIONS}
    for v in build.FMI_VERSIONS:
        result[(v, OTHER_N)] = build.lvca_fmu_path(v, OTHER_N, out_dir=folder)
        assert result[(v, OTHER_N)].is_file()
    return result


@pytest.fixture(scope="module")
def lvca_fmu(fmu_folder):
    """``lvca_fmu(n, circles=..., segments=...)``: the FMI 2.0 LVCA FMU for n robots and that
    obstacle capacity, built once per module (a crowd's build takes long: its description lists
    every output's dependence on every robot)."""
    folder, _ = fmu_folder
    built: dict[tuple[int, int, int], Path] = {}

    def get(n: int, circles: int = build.LVCA_DEFAULT_CIRCLES, segments: int = build.LVCA_DEFAULT_SEGMENTS) -> Path:
        if (n, circles, segments) not in built:
            with pytest.MonkeyPatch.context() as patch:
                # a build generates each description twice (the model folder, then check_model's
                # comparison with it); the generator is a pure function, so once is the same text
                patch.setattr(models.lvca_fmu, "lvca_description",
                              functools.lru_cache(maxsize=None)(models.lvca_fmu.lvca_description))
                target = next(t for t in build.lvca_targets(n, folder, circles=circles, segments=segments)
                              if t.fmi_version == 2)
                built[(n, circles, segments)] = build.build_target(target)
                assert models.lvca_fmu.lvca_description.cache_info().hits == len(build.FMI_VERSIONS)
        return built[(n, circles, segments)]
    return get


class Filter:
    """One LVCA FMU instance driven through fmpy's FMU2Slave / FMU3Slave."""

    def __init__(self, fmu: Path, parameters: dict[str, float] | None = None, *,
                 unzipdir: str | None = None):
        self.description = read_model_description(str(fmu))
        self.unzipdir = unzipdir or extract(str(fmu))
        self._own_dir = unzipdir is None
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        self.n = sum(name.endswith(".v_new") for name in self.vr)
        self.fmi2 = self.description.fmiVersion == "2.0"
        cls = FMU2Slave if self.fmi2 else FMU3Slave
        self.slave = cls(guid=self.description.guid, unzipDirectory=self.unzipdir,
                         modelIdentifier="LVCA", instanceName="lvca")
        self.slave.instantiate()
        self.set = self.slave.setReal if self.fmi2 else self.slave.setFloat64
        self.get = self.slave.getReal if self.fmi2 else self.slave.getFloat64
        if self.fmi2:
            self.slave.setupExperiment(startTime=0.0)
        else:
            self.slave.enterInitializationMode(startTime=0.0)
        try:
            if parameters:
                self.set([self.vr[k] for k in parameters], list(parameters.values()))
            if self.fmi2:
                self.slave.enterInitializationMode()
            self.slave.exitInitializationMode()
        except FMICallException:
            self.slave.freeInstance()
            raise
        self.inputs = [self.vr[f"robot{i}.{f}"] for f in FIELDS for i in range(1, self.n + 1)]
        self.outputs = [self.vr[f"robot{i}.{f}"] for f in ("v_new", "force") for i in range(1, self.n + 1)]
        self.k = 0

    def __call__(self, positions, theta, v, v_ref) -> tuple[np.ndarray, np.ndarray]:
        """Set the inputs, read (v_new, force); then one step, which must change nothing."""
        self.set(self.inputs, [*positions[:, 0], *positions[:, 1], *theta, *v, *v_ref])
        out = np.array(self.get(self.outputs))
        self.slave.doStep(currentCommunicationPoint=self.k * 0.01, communicationStepSize=0.01)
        self.k += 1
        return out[:self.n], out[self.n:]

    def free(self):
        self.slave.terminate()
        self.slave.freeInstance()
        if self._own_dir:
            shutil.rmtree(self.unzipdir, ignore_errors=True)


def scenes(n: int, count: int, seed: int):
    """Random scenes of n robots that exercise every situation: crowded (overlaps, in-in, ray
    mode), robots at rest, zero and reversed commands."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        spread = (0.5, 2.0, 6.0)[k % 3]
        positions = rng.uniform(-spread, spread, (n, 2))
        theta = rng.uniform(-4.0, 4.0, n)
        v = rng.uniform(-0.3, 0.7, n) * (rng.random(n) > 0.15)
        v_ref = rng.uniform(-0.8, 1.0, n) * (rng.random(n) > 0.1)
        yield positions, theta, v, v_ref


def same_bits(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("n", [build.LVCA_DEFAULT_ROBOTS, OTHER_N])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_bit_identical_to_the_python_filter(fmus, fmi_version, n):
    rng = np.random.default_rng(n)
    radius, v_max = rng.uniform(0.2, 0.6, n), rng.uniform(0.2, 1.0, n)
    tau, k_v = 4.0, 25.0
    parameters = {"tau": tau, "k_v": k_v}
    parameters |= {f"robot{i + 1}.radius": radius[i] for i in range(n)}
    parameters |= {f"robot{i + 1}.v_max": v_max[i] for i in range(n)}
    f = Filter(fmus[(fmi_version, n)], parameters)
    cut = 0
    try:
        assert f.n == n
        for positions, theta, v, v_ref in scenes(n, 400, seed=fmi_version):
            v_new, force = f(positions, theta, v, v_ref)
            expected = lvca_filter(positions, theta, v, v_ref, radius, v_max, tau)
            assert same_bits(v_new, expected), (positions, theta, v, v_ref, v_new, expected)
            assert same_bits(force, haptic_force(v_ref, expected, k_v))
            cut += int(np.any(np.abs(expected) < np.minimum(np.abs(v_ref), v_max)))
    finally:
        f.free()
    assert cut > 100  # the scenes do make the filter cut, so the equality means something


@pytest.mark.parametrize("infinity", [math.inf, sys.float_info.max])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_infinite_horizon_and_the_papers_head_on_check(fmus, fmi_version, infinity):
    """tau = +inf is set as inf or as DBL_MAX (for files and tools without inf); the
    head-on worked check of docs/method.md."""
    f = Filter(fmus[(fmi_version, 4)], {"tau": infinity, "k_v": 10.0})
    try:
        assert f.get([f.vr["tau"]]) == [math.inf]
        for positions, theta, v, v_ref in scenes(4, 100, seed=7):
            v_new, _ = f(positions, theta, v, v_ref)
            assert same_bits(v_new, lvca_filter(positions, theta, v, v_ref, 0.5, 0.5, math.inf))
    finally:
        f.free()
    f = Filter(fmus[(fmi_version, 4)], {"tau": 5.0, "k_v": 25.0})
    try:
        far = [[100.0, 0.0], [100.0, 10.0]]  # robots 3 and 4 far away, at rest
        v_new, force = f(np.array([[0.0, 0.0], [3.0, 0.0], *far]), np.array([0.0, math.pi, 0, 0]),
                         np.array([0.5, 0.5, 0, 0]), np.array([0.5, 0.5, 0, 0]))
        np.testing.assert_allclose(v_new[:2], [0.2, 0.2], rtol=1e-12)
        np.testing.assert_allclose(force[:2], [-7.5, -7.5], rtol=1e-12)  # -25 (0.5 - 0.2)
    finally:
        f.free()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_outputs_follow_the_inputs_without_a_step(fmus, fmi_version):
    """Direct feedthrough: a set is seen by the next get at the same time; doStep changes nothing."""
    f = Filter(fmus[(fmi_version, 4)])
    try:
        positions = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 5.0], [5.0, 5.0]])
        theta, v = np.array([0.0, math.pi, 0.0, 0.0]), np.array([0.5, 0.5, 0.0, 0.0])
        f.set(f.inputs, [*positions[:, 0], *positions[:, 1], *theta, *v, 0.5, 0.5, 0.3, -0.3])
        before = f.get(f.outputs)
        f.set([f.vr["robot1.v_ref"]], [0.1])  # below the bound 0.2: not cut
        assert f.get([f.vr["robot1.v_new"], f.vr["robot1.force"]]) == [0.1, 0.0]
        f.set([f.vr["robot1.v_ref"]], [0.5])
        assert f.get(f.outputs) == before
        f.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.5)
        assert f.get(f.outputs) == before
        assert f.get([f.vr["time"]]) == [0.5]
    finally:
        f.free()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_start_values_are_the_c_defaults_and_bad_values_are_refused(fmus, fmi_version):
    fmu = fmus[(fmi_version, 4)]
    description = read_model_description(str(fmu))
    starts = {v.name: float(v.start) for v in description.modelVariables if v.start is not None}
    assert starts["tau"] == 5.0 and starts["k_v"] == 25.0 and starts["robot4.radius"] == 0.5
    assert starts["variant"] == 0.0 and starts["robot2.brake_decel"] == sys.float_info.max
    f = Filter(fmu)
    try:  # DBL_MAX, the descriptions' infinity, reads as inf
        assert f.get([f.vr[name] for name in starts]) == [math.inf if value == sys.float_info.max else value
                                                          for value in starts.values()]
    finally:
        f.free()
    for name, value in (("robot2.radius", 0.0), ("tau", -1.0), ("tau", -math.inf), ("tau", math.nan),
                        ("robot3.v_max", -0.1), ("k_v", math.inf), ("variant", 0.5), ("variant", 2.0),
                        ("h", 0.0), ("h", math.inf), ("robot1.footprint_radius", 0.0),
                        ("robot2.brake_decel", 0.0), ("robot2.brake_decel", -math.inf),
                        ("robot3.brake_lag", -0.1), ("robot4.brake_creep", math.nan),
                        ("robot1.brake_delay", math.inf)):
        with pytest.raises(FMICallException):
            Filter(fmu, {name: value})
    f = Filter(fmu)
    try:
        with pytest.raises(FMICallException):
            f.set([f.vr["robot1.x"]], [math.nan])
        with pytest.raises(FMICallException):  # parameters are fixed after initialisation
            f.set([f.vr["k_v"]], [1.0])
        assert f.get([f.vr["k_v"], f.vr["robot2.radius"], f.vr["robot1.x"]]) == [25.0, 0.5, 0.0]
    finally:
        f.free()


@pytest.mark.parametrize("n", [build.LVCA_DEFAULT_ROBOTS, OTHER_N])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmpy_validates_the_fmu(fmus, fmi_version, n):
    assert validate_fmu(str(fmus[(fmi_version, n)])) == []
    description = read_model_description(str(fmus[(fmi_version, n)]))
    assert f"for {n} robots" in description.description
    assert description.guid.endswith(f"{n:012x}}}")


def test_descriptions_are_generated_from_config_h(fmus, tmp_path):
    assert build.check_model(build.LVCA) == []
    for version in build.FMI_VERSIONS:
        committed = (build.MODELS_DIR / "LVCA" / f"FMI{version}.xml").read_text()
        assert committed == build.lvca_description(build.LVCA_DEFAULT_ROBOTS, version)
    folder = build.lvca_model_dir(OTHER_N, tmp_path)
    expected = build.config_value_references(build.LVCA, folder)
    obstacles = 2 + 3 * build.LVCA_DEFAULT_CIRCLES + 4 * build.LVCA_DEFAULT_SEGMENTS
    assert len(expected) == 5 + 14 * OTHER_N + obstacles and expected["robot3.force"] == 5 + 14 * 2 + 8
    assert expected["h"] == 4 and expected["robot2.brake_creep"] == 5 + 14 + 13
    # the obstacles follow the robots: the counts, the circles, then the segments
    assert expected["n_circles"] == 5 + 14 * OTHER_N and expected["circle1.cx"] == 5 + 14 * OTHER_N + 2
    assert expected["segment1.ax"] == 5 + 14 * OTHER_N + 2 + 3 * build.LVCA_DEFAULT_CIRCLES
    assert expected[f"segment{build.LVCA_DEFAULT_SEGMENTS}.by"] == len(expected) - 1
    for version in build.FMI_VERSIONS:
        assert dict(build.description_value_references(folder / f"FMI{version}.xml")) == expected
    # an edited description is caught before a build
    text = (folder / "FMI3.xml").read_text()
    (folder / "FMI3.xml").write_text(text.replace('unit="N"', 'unit="N.s/m"', 1))
    assert any("FMI3.xml differs" in p for p in build.check_model(build.LVCA, folder))
    with pytest.raises(build.BuildError, match="robots"):
        build.lvca_config(0)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_feedthrough_is_declared(fmus, fmi_version):
    """v_new_i and force_i depend on every robot's x, y, theta, v and on robot i's own v_ref."""
    description = read_model_description(str(fmus[(fmi_version, OTHER_N)]))
    outputs = {u.variable.name: {d.name for d in u.dependencies} for u in description.outputs}
    assert sorted(outputs) == sorted(f"robot{i}.{f}" for i in range(1, OTHER_N + 1) for f in ("v_new", "force"))
    for i in range(1, OTHER_N + 1):
        expected = {f"robot{j}.{f}" for j in range(1, OTHER_N + 1) for f in FIELDS[:4]} | {f"robot{i}.v_ref"}
        assert outputs[f"robot{i}.v_new"] == expected == outputs[f"robot{i}.force"]
    initial = {u.variable.name: {d.name for d in u.dependencies} for u in description.initialUnknowns}
    assert "k_v" in initial["robot2.force"] and "k_v" not in initial["robot2.v_new"]
    assert {"tau", "robot1.radius", "robot3.radius", "robot2.v_max"} <= initial["robot2.v_new"]
    # the safe variant: the others' reserves and stopping distances too
    assert {"variant", "h", "robot1.v_max", "robot3.footprint_radius", "robot1.brake_lag", "robot3.brake_decel",
            "robot1.brake_delay", "robot3.brake_creep"} <= initial["robot2.v_new"]
    # no state: a Co-Simulation FMU without derivatives
    assert description.derivatives == [] and description.modelExchange is None


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_simulate_fmu_with_inputs(fmus, fmi_version):
    """fmpy's own master, with a structured input signal and parameters as start values."""
    scene = next(scenes(4, 3, seed=11))
    positions, theta, v, v_ref = scene
    names = [f"robot{i}.{f}" for f in FIELDS for i in range(1, 5)]
    values = [*positions[:, 0], *positions[:, 1], *theta, *v, *v_ref]
    signal = np.array([(0.0, *values), (1.0, *values)], dtype=[("time", float)] + [(n, float) for n in names])
    result = simulate_fmu(str(fmus[(fmi_version, 4)]), stop_time=1.0, output_interval=0.25, input=signal,
                          start_values={"tau": 3.0, "k_v": 2.0},
                          output=[f"robot{i}.{f}" for f in ("v_new", "force") for i in range(1, 5)])
    expected = lvca_filter(positions, theta, v, v_ref, 0.5, 0.5, 3.0)
    assert len(result) == 5
    for row in result:
        assert same_bits([row[f"robot{i}.v_new"] for i in range(1, 5)], expected)
        assert same_bits([row[f"robot{i}.force"] for i in range(1, 5)], haptic_force(v_ref, expected, 2.0))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmpy_rebuilds_the_fmu_from_its_sources(fmus, fmi_version, tmp_path):
    """The FMU is self-contained: `fmpy compile` (CMake over sources/) gives a binary with the
    same results, as long as the compiler does not contract multiply-adds."""
    from fmpy.build import build_platform_binary

    assert shutil.which("cmake"), "fmpy compile needs cmake (Debian: apt-get install cmake)"
    unzipdir = Path(extract(str(fmus[(fmi_version, 4)]), unzipdir=tmp_path / "fmu"))
    assert {"lvca_kernel.c", "lvca_kernel.h", "model.c", "config.h"} <= {
        p.name for p in (unzipdir / "sources").iterdir()}
    binary = next((unzipdir / "binaries").rglob("LVCA.so"))
    binary.unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(unzipdir, build_dir=tmp_path / "cmake")
    assert binary.is_file()
    f = Filter(fmus[(fmi_version, 4)], unzipdir=str(unzipdir))
    try:
        for positions, theta, v, v_ref in scenes(4, 50, seed=3):
            v_new, _ = f(positions, theta, v, v_ref)
            assert same_bits(v_new, lvca_filter(positions, theta, v, v_ref, 0.5, 0.5, 5.0))
    finally:
        f.free()


def test_lvca_robots_option_builds_another_n(fmu_folder, monkeypatch, capsys):
    """`python -m models.build --lvca-robots N` (run by the fmu_folder fixture, on a folder
    whose other FMUs are current) builds LVCA_<N>.fmu in both versions besides LVCA.fmu."""
    folder, out = fmu_folder
    for version in build.FMI_VERSIONS:
        assert f"built {version}.0/LVCA_{OTHER_N}.fmu" in out
        assert f"{version}.0/LVCA.fmu is up to date" in out  # the default one is still a target
    names = [v.name for v in read_model_description(str(folder / "3.0" / f"LVCA_{OTHER_N}.fmu")).modelVariables]
    assert f"robot{OTHER_N}.force" in names and f"robot{OTHER_N + 1}.x" not in names
    monkeypatch.setenv("LVCA_FMU_DIR", str(folder))
    assert build.main(["--lvca-robots", str(OTHER_N)]) == 0  # incremental: nothing rebuilt
    assert "built" not in capsys.readouterr().out
    assert build.main(["--lvca-robots", "0"]) == 2
    assert build.main(["--lvca-robots", "2", "--lvca-segments", "-1"]) == 2
    assert "--lvca-segments -1: the LVCA FMU takes 0 to 10000 of each kind" in capsys.readouterr().err


# ---- other FMI tools -----------------------------------------------------------------------

def load_ecospy():
    """ecospy, or skip when it is not installed (the `cosim` extra). Its libecosc.so needs
    libtbb.so.12, which the `tbb` wheel puts in <venv>/lib, outside the loader's path."""
    from orchestrator.ssp import load_ecospy as load
    try:
        return load()
    except ImportError as error:
        pytest.skip(f"ecospy cannot be loaded: {error}")


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_runs_in_ecospy(fmus, fmi_version):
    ecospy = load_ecospy()
    scene = next(scenes(4, 1, seed=5))
    positions, theta, v, v_ref = scene
    with ecospy.EcosSimulationStructure() as structure:
        structure.add_model("lvca", str(fmus[(fmi_version, 4)]))
        structure.add_parameter_set("initial", {"lvca::tau": 2.0, "lvca::k_v": 3.0})
        with ecospy.EcosSimulation(structure=structure, step_size=0.01) as sim:
            sim.init(parameter_set="initial")
            for i in range(4):
                for name, value in zip(FIELDS, (positions[i, 0], positions[i, 1], theta[i], v[i], v_ref[i])):
                    sim.set_real(f"lvca::robot{i + 1}.{name}", float(value))
            sim.step(1)
            v_new = [sim.get_real(f"lvca::robot{i}.v_new") for i in range(1, 5)]
            force = [sim.get_real(f"lvca::robot{i}.force") for i in range(1, 5)]
            assert sim.get_real("lvca::tau") == 2.0
            sim.terminate()
    expected = lvca_filter(positions, theta, v, v_ref, 0.5, 0.5, 2.0)
    assert same_bits(v_new, expected) and same_bits(force, haptic_force(v_ref, expected, 3.0))


def test_runs_in_libcosimpy(fmus):
    libcosimpy = pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    assert libcosimpy
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(step_size=10_000_000)  # ns
    slave = CosimLocalSlave(fmu_path=str(fmus[(2, 4)]), instance_name="lvca")
    index = execution.add_local_slave(local_slave=slave)
    vr = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator)
    execution.real_initial_value(index, vr["k_v"], 4.0)
    scenes_ = list(scenes(4, 3, seed=9))
    positions, theta, v, v_ref = scenes_[0]
    refs = [vr[f"robot{i}.{f}"] for f in FIELDS for i in range(1, 5)]
    for vref, value in zip(refs, [*positions[:, 0], *positions[:, 1], *theta, *v, *v_ref]):
        execution.real_initial_value(index, vref, float(value))
    assert execution.step(1)
    outputs = [vr[f"robot{i}.{f}"] for f in ("v_new", "force") for i in range(1, 5)]
    values = observer.last_real_values(index, outputs)
    expected = lvca_filter(positions, theta, v, v_ref, 0.5, 0.5, 5.0)
    assert same_bits(values[:4], expected) and same_bits(values[4:], haptic_force(v_ref, expected, 4.0))
    # the override manipulator changes inputs between steps
    positions, theta, v, v_ref = scenes_[2]
    manipulator.slave_real_values(index, refs, [*positions[:, 0], *positions[:, 1], *theta, *v, *v_ref])
    assert execution.step(1)
    values = observer.last_real_values(index, outputs)
    assert same_bits(values[:4], lvca_filter(positions, theta, v, v_ref, 0.5, 0.5, 5.0))


def test_libcosimpy_has_no_fmi3_loader(fmus):
    """Why the tests run libcosimpy on FMI 2.0 only: libcosim refuses the FMU (and libcosimpy
    would pass the NULL slave on and crash, so the creation is checked, not the addition)."""
    pytest.importorskip("libcosimpy")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    slave = CosimLocalSlave(fmu_path=str(fmus[(3, 4)]), instance_name="lvca")
    assert not slave.ptr()
    assert "Unsupported FMI version" in get_last_error_message()


def stack_scratch_bytes(n: int, tmp_path: Path) -> int:
    """What models/LVCA/model.c needs for n robots on the stack: the larger of the kernels'
    LVCA_WORKSPACE_BYTES(n) and LVCA_SAFE_SCRATCH_BYTES(n), from their headers (compiled)."""
    program = tmp_path / "bytes.c"
    program.write_text('#include <stdio.h>\n#include "lvca_safe.h"\nint main(void) {\n'
                       f'    long p = LVCA_WORKSPACE_BYTES({n}L), s = LVCA_SAFE_SCRATCH_BYTES({n}L);\n'
                       '    printf("%ld\\n", p > s ? p : s);\n    return 0;\n}\n')
    subprocess.run(["cc", f"-I{KERNEL_DIR}", str(program), "-o", str(tmp_path / "bytes")], check=True)
    return int(subprocess.run([str(tmp_path / "bytes")], capture_output=True, text=True, check=True).stdout)


#: a crowd past the stack's 64 KiB (model.c), the smallest of those that are quick to build
ALLOCATING_CROWD = 250


@pytest.mark.parametrize("n", [60, ALLOCATING_CROWD])
def test_a_crowd_fmu_uses_the_grid_and_gives_the_kernels_bits(lvca_fmu, tmp_path, n):
    """Past 48 robots the kernel searches a grid: on the stack workspace of
    lvca_workspace_init (n = 60) and on one it allocates (n = 250, over 64 KiB)."""
    assert (stack_scratch_bytes(n, tmp_path) > 65536) == (n == ALLOCATING_CROWD)
    f = Filter(lvca_fmu(n))
    try:
        rng = np.random.default_rng(n)
        for _ in range(3):
            positions = rng.uniform(0.0, 2.0 * math.sqrt(n), (n, 2))
            theta, v = rng.uniform(-math.pi, math.pi, n), rng.uniform(0.0, 0.5, n)
            v_ref = np.full(n, 0.5)
            v_new, force = f(positions, theta, v, v_ref)
            expected = lvca_filter(positions, theta, v, v_ref, 0.5, 0.5, 5.0)
            assert same_bits(v_new, expected) and np.sum(expected != v_ref) > n // 20
    finally:
        f.free()


# ---- the safe variant (variant = 1) -------------------------------------------------------

def safe_setup(n: int, seed: int, h: float = 0.01):
    """FMU parameters for the safe variant, and lvca_filter_safe's footprint and Braking for them:
    mixed braking models (an unlimited deceleration, delays, creep)."""
    rng = np.random.default_rng(seed)
    footprint = rng.uniform(0.1, 0.3, n)
    braking = lvca.Braking(lag=rng.uniform(0.0, 0.3, n),
                           decel=np.where(np.arange(n) % 3 == 1, math.inf, rng.uniform(0.5, 3.0, n)),
                           delay=rng.choice([0.0, 0.02, 0.05], n), creep=rng.choice([0.0, 0.01, 0.02], n))
    parameters = {"variant": 1.0, "h": h, "tau": 5.0, "k_v": 25.0}
    for i in range(n):
        parameters |= {f"robot{i + 1}.footprint_radius": footprint[i], f"robot{i + 1}.brake_lag": braking.lag[i],
                       f"robot{i + 1}.brake_decel": braking.decel[i], f"robot{i + 1}.brake_delay": braking.delay[i],
                       f"robot{i + 1}.brake_creep": braking.creep[i]}
    return parameters, footprint, braking


def stepped_run(f: Filter, n: int, steps: int, seed: int, footprint, braking, h: float = 0.01,
                spread: float = 1.0, obstacles=None):
    """Run the FMU and lvca_filter_safe side by side, the robots moving by their speeds (which lag
    v_new) and turning; v_ref changes every 40 steps. Asserts the same bits at every step; returns
    the modes seen."""
    rng = np.random.default_rng(seed)
    state = lvca.HoldState(n)
    P = rng.uniform(-spread, spread, (n, 2))
    th, v, omega = rng.uniform(-3.0, 3.0, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-1.0, 1.0, n)
    modes = set()
    for k in range(steps):
        if k % 40 == 0:
            v_ref = rng.choice([0.5, -0.5, 0.0, 0.3], n)
        v_new, force = f(P, th, v, v_ref)
        d = lvca.lvca_filter_safe_diagnostics(P, th, v, v_ref, 0.5, 0.5, 5.0, h, footprint, braking, state,
                                              obstacles=obstacles)
        assert same_bits(v_new, d.v_new), (k, v_new, d.v_new, d.mode)
        assert same_bits(force, haptic_force(v_ref, d.v_new, 25.0))
        modes |= set(d.mode.tolist())
        hx, hy = _kernel.headings(th)
        P = P + h * np.stack([v * hx, v * hy], axis=1)
        th, v = th + h * omega, v + 0.3 * (d.v_new - v)
    return modes


@pytest.mark.parametrize("n", [build.LVCA_DEFAULT_ROBOTS, OTHER_N])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_safe_variant_gives_the_bits_of_lvca_filter_safe(fmus, fmi_version, n):
    parameters, footprint, braking = safe_setup(n, seed=n + fmi_version)
    f = Filter(fmus[(fmi_version, n)], parameters)
    try:
        modes = stepped_run(f, n, 400, seed=fmi_version, footprint=footprint, braking=braking)
    finally:
        f.free()
    assert {4, 5} <= modes and len(modes) >= 4, modes  # brake and anchor: the hold state matters


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_safe_variant_state_advances_at_each_do_step(fmus, fmi_version):
    """Gets read the state, doStep advances it (computing the outputs if no one asked); the FMU
    state functions save and restore the hold; a step longer than h is refused. Robot 2, held at
    rest in front of robot 1, anchors at the first step and then creeps 5 mm a step: its hold
    pushes back toward the anchor, so its command depends on the state."""
    n = 4
    parameters, footprint, braking = safe_setup(n, seed=1, h=0.05)
    f = Filter(fmus[(fmi_version, n)], parameters)
    slave = f.slave
    th, v, v_ref = np.array([0.0, math.pi, 1.0, 2.0]), np.array([0.3, 0.0, 0.01, 0.0]), np.full(n, 0.5)

    def positions(k):
        return np.array([[0.0, 0.0], [0.6 - 0.005 * k, 0.0], [3.0, 3.0], [-3.0, 3.0]])

    def set_inputs(k):
        P = positions(k)
        f.set(f.inputs, [*P[:, 0], *P[:, 1], *th, *v, *v_ref])

    state = lvca.HoldState(n)
    try:
        set_inputs(0)
        first = f.get(f.outputs)
        assert f.get(f.outputs) == first  # a get changes nothing
        expected = lvca.lvca_filter_safe(positions(0), th, v, v_ref, 0.5, 0.5, 5.0, 0.05, footprint, braking, state)
        assert same_bits(first[:n], expected) and state.anchored[1]
        saved = slave.getFMUState()
        outputs = []
        for k in range(1, 4):
            slave.doStep(currentCommunicationPoint=(k - 1) * 0.05, communicationStepSize=0.05)
            set_inputs(k)
            outputs.append(f.get(f.outputs))
            expected = lvca.lvca_filter_safe(positions(k), th, v, v_ref, 0.5, 0.5, 5.0, 0.05, footprint, braking,
                                             state)
            assert same_bits(outputs[-1][:n], expected), k
            assert outputs[-1][1] < 0.0  # it crept forward (to -x): it reverses, against v_ref's sign
        slave.setFMUState(saved)
        assert f.get(f.outputs) == first
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.05)  # no get: computed here
        set_inputs(1)
        assert f.get(f.outputs) == outputs[0]
        with pytest.raises(FMICallException):
            slave.doStep(currentCommunicationPoint=0.05, communicationStepSize=0.1)
        slave.freeFMUState(saved)
    finally:
        f.free()


def test_safe_variant_crowd_fmu_scans(lvca_fmu):
    """60 robots: the safe pass scans the neighbours column by column, on the stack scratch."""
    n = 60
    parameters, footprint, braking = safe_setup(n, seed=4)
    f = Filter(lvca_fmu(n), parameters)
    try:
        modes = stepped_run(f, n, 30, seed=5, footprint=footprint, braking=braking, spread=5.0)
    finally:
        f.free()
    assert len(modes) >= 4, modes


# ---- static obstacles (circles and segments as parameters) -----------------------------------

def obstacle_parameters(ob: lvca.Obstacles) -> dict[str, float]:
    """The FMU parameters of ``ob``: the counts, circle<c>.cx/cy/r and segment<s>.ax/ay/bx/by."""
    parameters = {"n_circles": float(len(ob.circles)), "n_segments": float(len(ob.segments))}
    for c, row in enumerate(ob.circles, start=1):
        parameters |= {f"circle{c}.{k}": float(x) for k, x in zip(("cx", "cy", "r"), row)}
    for s, row in enumerate(ob.segments, start=1):
        parameters |= {f"segment{s}.{k}": float(x) for k, x in zip(("ax", "ay", "bx", "by"), row)}
    return parameters


def random_obstacles(rng, circles: int, segments: int, polygon: bool) -> lvca.Obstacles:
    """Circles and segments among the robots of scenes(), and a triangle's edges if ``polygon``."""
    centres = rng.uniform(-3.0, 3.0, (circles, 2))
    ends = rng.uniform(-3.0, 3.0, (segments, 2, 2))
    polygons = [[(-1.0, -1.0), (1.5, -0.5), (0.0, 1.2)]] if polygon else []
    return lvca.Obstacles.from_shapes(circles=[(c, r) for c, r in zip(centres, rng.uniform(0.1, 0.8, circles))],
                                      segments=[(a, b) for a, b in ends], polygons=polygons)


@pytest.fixture(scope="module")
def capacity_fmu(lvca_fmu) -> Path:
    """An FMI 2.0 LVCA FMU for OTHER_N robots with another obstacle capacity: 1 circle, 12 segments."""
    return lvca_fmu(OTHER_N, circles=1, segments=12)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_obstacles_give_the_bits_of_lvca_filter(fmus, fmi_version):
    """The paper's filter with circles, segments and a polygon's edges: lvca_filter(..., obstacles) bit
    for bit, the force following the cut; scenes in which the obstacles cut."""
    n = build.LVCA_DEFAULT_ROBOTS
    rng = np.random.default_rng(10 + fmi_version)
    radius, v_max, tau, k_v = rng.uniform(0.2, 0.6, n), rng.uniform(0.2, 1.0, n), 4.0, 25.0
    cut_by_obstacles = 0
    for trial in range(4):
        ob = random_obstacles(rng, circles=trial % 3 + 1, segments=trial + 1, polygon=trial % 2 == 1)
        parameters = {"tau": tau, "k_v": k_v} | obstacle_parameters(ob)
        parameters |= {f"robot{i + 1}.radius": radius[i] for i in range(n)}
        parameters |= {f"robot{i + 1}.v_max": v_max[i] for i in range(n)}
        f = Filter(fmus[(fmi_version, n)], parameters)
        try:
            for positions, theta, v, v_ref in scenes(n, 100, seed=trial):
                v_new, force = f(positions, theta, v, v_ref)
                expected = lvca_filter(positions, theta, v, v_ref, radius, v_max, tau, obstacles=ob)
                assert same_bits(v_new, expected), (trial, positions, theta, v, v_ref, v_new, expected)
                assert same_bits(force, haptic_force(v_ref, expected, k_v))
                without = lvca_filter(positions, theta, v, v_ref, radius, v_max, tau)
                cut_by_obstacles += int(np.any(expected != without))
        finally:
            f.free()
    assert cut_by_obstacles > 50  # the obstacles do cut, so the equality means something


def test_unused_obstacle_slots_are_ignored_and_a_build_takes_another_capacity(capacity_fmu):
    """Slots past n_circles and n_segments change nothing; a build for 1 circle and 12 segments
    holds a rectangle's walls and a hexagon's edges and gives lvca_filter's bits."""
    n = OTHER_N
    description = read_model_description(str(capacity_fmu))
    names = {v.name for v in description.modelVariables}
    assert {"circle1.r", "segment12.by"} <= names and not {"circle2.cx", "segment13.ax"} & names
    assert capacity_fmu.name == f"LVCA_{n}_c1_s12.fmu" and validate_fmu(str(capacity_fmu)) == []
    hexagon = [(1.2 * math.cos(a), 1.2 * math.sin(a)) for a in np.arange(6) * math.pi / 3]
    walls = [((-3, -3), (3, -3)), ((3, -3), (3, 3)), ((3, 3), (-3, 3)), ((-3, 3), (-3, -3))]
    ob = lvca.Obstacles.from_shapes(circles=[((2.0, 2.0), 0.3)], segments=walls, polygons=[hexagon])
    assert len(ob.segments) == 10
    # slots 11 and 12 hold walls across the room, which must not count
    decoys = {"segment11.ax": -3.0, "segment11.ay": 0.0, "segment11.bx": 3.0, "segment11.by": 0.0,
              "segment12.ax": 0.0, "segment12.ay": -3.0, "segment12.bx": 0.0, "segment12.by": 3.0}
    f = Filter(capacity_fmu, obstacle_parameters(ob) | decoys)
    cut = 0
    try:
        for positions, theta, v, v_ref in scenes(n, 150, seed=7):
            v_new, _ = f(positions, theta, v, v_ref)
            expected = lvca_filter(positions, theta, v, v_ref, 0.5, 0.5, 5.0, obstacles=ob)
            assert same_bits(v_new, expected)
            cut += int(np.any(expected != lvca_filter(positions, theta, v, v_ref, 0.5, 0.5, 5.0)))
    finally:
        f.free()
    assert cut > 20


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_obstacle_counts_and_degenerate_segments_are_refused(fmus, fmi_version):
    fmu = fmus[(fmi_version, build.LVCA_DEFAULT_ROBOTS)]
    for name, value in (("n_circles", build.LVCA_DEFAULT_CIRCLES + 1.0), ("n_segments", -1.0),
                        ("n_segments", 1.5), ("n_circles", math.inf), ("circle1.r", 0.0), ("circle2.r", -1.0),
                        ("segment1.ax", math.nan)):
        with pytest.raises(FMICallException):
            Filter(fmu, {name: value})
    # a segment's ends are set one by one, so a degenerate one is refused when the filter runs
    f = Filter(fmu, {"n_segments": 1.0, "segment1.bx": 0.0})
    try:
        f.set(f.inputs, [0.0] * len(f.inputs))
        with pytest.raises(FMICallException):
            f.get(f.outputs)
    finally:
        f.free()
    f = Filter(fmu, {"n_circles": float(build.LVCA_DEFAULT_CIRCLES), "n_segments": 0.0})
    try:  # every slot's default is a valid obstacle (r = 1 m), so a full count of them runs
        assert f.get([f.vr["circle1.r"], f.vr["segment1.bx"], f.vr["n_circles"]]) == [
            1.0, 1.0, float(build.LVCA_DEFAULT_CIRCLES)]
        f.set(f.inputs, [0.0] * len(f.inputs))
        assert len(f.get(f.outputs)) == 2 * f.n
    finally:
        f.free()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_safe_variant_with_obstacles_gives_the_bits_of_lvca_filter_safe(fmus, fmi_version):
    n = build.LVCA_DEFAULT_ROBOTS
    parameters, footprint, braking = safe_setup(n, seed=20 + fmi_version)
    ob = lvca.Obstacles.from_shapes(circles=[((0.3, 0.2), 0.25)],
                                    segments=[((-1.2, -1.0), (1.2, -1.1)), ((1.1, -1.0), (1.0, 1.2))])
    f = Filter(fmus[(fmi_version, n)], parameters | obstacle_parameters(ob))
    try:
        modes = stepped_run(f, n, 300, seed=fmi_version, footprint=footprint, braking=braking, obstacles=ob)
    finally:
        f.free()
    assert len(modes) >= 3, modes
