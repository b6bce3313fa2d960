"""The braking models for the filter's run set-up: read from an analysis.json, or measured at
start-up and cached (in memory per process, and on disk)."""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

from .drive import Driver
from .errors import AnalysisError
from .delay import loop_delay
from .experiments import AUTO_SPEEDS, measure_braking
from .model import BrakingModel, with_delay

__all__ = ["auto_braking", "cache_dir", "cache_key", "fmu_sha256", "load_braking"]


def load_braking(path, robot_names) -> dict[str, BrakingModel]:
    """Each robot's :class:`BrakingModel` from the ``analysis.json`` at ``path`` (``robots.<name>.braking``).

    Raises
    ------
    AnalysisError
        If the file cannot be read or is not an analysis.json, if a robot is missing (run
        ``lvca analyze SCENARIO``), or if a key of its entry is missing, naming the file, the robot
        and the key.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise AnalysisError(f"{str(path)!r}: cannot read the braking models ({exc}); give the analysis.json "
                            "that `lvca analyze SCENARIO --out DIR` wrote") from None
    robots = data.get("robots") if isinstance(data, dict) else None
    if not isinstance(robots, dict):
        raise AnalysisError(f"{str(path)!r}: no \"robots\" table, so not an analysis.json of `lvca analyze`; "
                            "run `lvca analyze SCENARIO --out DIR` and give DIR/analysis.json")
    out = {}
    for name in robot_names:
        if name not in robots:
            raise AnalysisError(f"{str(path)!r}: robot {name!r} is missing (the file has {sorted(robots)[:8]}); "
                                f"run `lvca analyze SCENARIO` on the scenario of robot {name!r} and give its "
                                "analysis.json")
        entry = robots[name]
        if not isinstance(entry, dict) or "braking" not in entry:
            raise AnalysisError(f"{str(path)!r}: robot {name!r}: the key robots.{name}.braking is missing (written by "
                                "an older lvca analyze); run `lvca analyze SCENARIO` again")
        out[name] = BrakingModel.from_json(entry["braking"], f"{str(path)!r}: robot {name!r}: robots.{name}.braking")
    return out


_MEMORY: dict[str, BrakingModel] = {}
#: Measurements of this process by the key without the delays (robots that differ only there share one).
_MEASURED: dict[str, BrakingModel] = {}
_HASHES: dict[tuple, str] = {}


def _sha256(fmu: Path) -> str:
    stat = fmu.stat()
    key = (str(fmu.resolve()), stat.st_size, stat.st_mtime_ns)
    if key not in _HASHES:
        digest = hashlib.sha256()
        with open(fmu, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        _HASHES[key] = digest.hexdigest()
    return _HASHES[key]


def fmu_sha256(fmu) -> str:
    """The sha256 of the FMU file (hex), cached per path, size and modification time."""
    return _sha256(Path(fmu))


def cache_dir() -> Path:
    """``$LVCA_CACHE_DIR``, else ``braking/`` in the per-user cache of lvca-cosim
    (:func:`models.paths.user_cache_dir`, beside the FMUs and the compiled loop)."""
    if os.environ.get("LVCA_CACHE_DIR"):
        return Path(os.environ["LVCA_CACHE_DIR"])
    from models.paths import user_cache_dir

    return user_cache_dir() / "braking"


def _omega_limit(scenario, robot) -> float:
    operator = getattr(robot, "operator", None) or {}
    w = operator.get("omega_max", scenario.filter.omega_max) if isinstance(operator, dict) else scenario.filter.omega_max
    return float(w)


def cache_key(scenario, robot, n_speeds: int = AUTO_SPEEDS, with_delays: bool = True) -> str:
    """The hex key of ``robot``'s braking model: sha256 of (FMU sha256, parameters other than the
    start pose, ports, h, v_max, omega_max, delays, site, grid); without ``with_delays`` the key
    of the measurement alone (the delays and the site only enter ``delay_s``)."""
    from .start import robot_start_parameters
    from lvca.safe_reference import HOLD_KD, HOLD_KD_MAX, HOLD_KP

    spec = robot.plant
    fmu = Path(spec.fmu)
    start = robot_start_parameters(robot)
    delay = loop_delay(scenario, robot)
    parts = {"fmu_sha256": _sha256(fmu),
             "parameters": sorted((k, float(v)) for k, v in spec.parameters.items() if k not in start),
             "ports": sorted((r, p.variable, p.scale) for r, p in spec.ports.items()),
             "h": scenario.h, "v_max": float(robot.v_max), "omega_max": _omega_limit(scenario, robot),
             "speeds": n_speeds, "version": 4, "hold": [HOLD_KP, HOLD_KD, HOLD_KD_MAX]}  # measured under the filter's hold
    if with_delays:
        parts |= {"delays": delay, "site": delay["site"]}
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def auto_braking(scenario, robots, n_speeds: int = AUTO_SPEEDS) -> dict[str, BrakingModel]:
    """Each robot's :class:`BrakingModel`, measured at start-up (see the module docstring).

    ``scenario`` is a loaded :class:`orchestrator.scenario.Scenario`, ``robots`` some of its
    RobotConfig. Robots with the same key share one measurement (and robots that differ only in
    their delays share it within a process); a key found in memory or in :func:`cache_dir` is not
    measured again. A cache file that cannot be read is measured
    again and rewritten; one that cannot be written leaves the memory cache.
    """
    out = {}
    folder = cache_dir()
    for robot in robots:
        key = cache_key(scenario, robot, n_speeds)
        model = _MEMORY.get(key)
        if model is None:
            file = folder / f"{key}.json"
            try:
                model = BrakingModel.from_json(json.loads(file.read_text(encoding="utf-8")), str(file))
            except (OSError, ValueError, AnalysisError):
                model = None
            if model is None:
                plant_key = cache_key(scenario, robot, n_speeds, with_delays=False)
                measured = _MEASURED.get(plant_key)
                if measured is None:
                    w = _omega_limit(scenario, robot)
                    with Driver(robot.plant, scenario.h) as driver:
                        measured = _MEASURED[plant_key] = measure_braking(driver, float(robot.v_max), w, n_speeds)
                model = with_delay(measured, loop_delay(scenario, robot))
                try:
                    _write_atomic(file, json.dumps(model.to_json(), indent=1) + "\n")
                except OSError:
                    pass  # a read-only cache: measured again next process
            _MEMORY[key] = model
        out[robot.name] = model
    return out
