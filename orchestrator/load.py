"""Loading a scenario to run it: the data model's parser with the FMU checks and the operator sources.

:func:`orchestrator.scenario.parse_scenario` checks a scenario as data. :func:`load_scenario`
hands it what only this floor knows: :class:`PlantChecks` reads each robot's plant FMU
(through :mod:`orchestrator.fmu`, building the project's own FMUs first if missing) and
:func:`orchestrator.operators.build_source` builds each operator source. Every problem, of the
data and of the FMUs alike, is raised together in one ScenarioError (docs/architecture.md).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from .fmu import check_plant_fmu, read_description
from .fmu.ports import parameter_problems
from .fmu.start import resolve_start, start_pose, start_ports
from .operators import build_source
from .scenario import Scenario, parse_scenario
from .scenario.plant import PlantSpec


def ensure_project_fmu(fmu_path: Path) -> None:
    """Build the project's own FMUs on first use, so no user meets a missing one: when
    ``fmu_path`` is one of them, its sources are hashed and, if it is missing or stale, every
    stale one is built (:func:`models.build.ensure_built`). :class:`PlantChecks` calls this
    once per distinct FMU file of a scenario, not once per robot."""
    try:
        from models import build
    except ImportError:
        return
    fmu_path = Path(fmu_path).resolve()
    if build.output_dir().resolve() in fmu_path.parents:
        build.ensure_built(fmus=[fmu_path])


class PlantChecks:
    """The checks of the robots' plant FMUs for one scenario (:class:`~orchestrator.scenario.hooks.PlantChecks`),
    each FMU's model description read once however many robots share it. ``build``: build the
    project's own FMUs (``{fmus}/...``) that are missing or stale first, as a run does."""

    def __init__(self, build: bool = True):
        self.build = build
        self._descriptions: dict[str, tuple] = {}
        self._ensured: set[str] = set()  # the FMU files whose build was checked
        self._mappings: dict[str, list] = {}  # an FMU and port mapping's problems, by repr of both

    def description(self, fmu: Path):
        """``read_description(fmu)``, read once per scenario."""
        key = str(fmu)
        if key not in self._descriptions:
            self._descriptions[key] = read_description(fmu)
        return self._descriptions[key]

    def problems(self, spec: PlantSpec, fmu: str, prefix: str) -> list[tuple[str, object, str]]:
        """Why the FMU cannot serve ``spec``: at ``<prefix>fmu`` (the FMU's), ``<prefix>parameters.NAME``
        and ``<prefix>start_parameters.ROLE`` (the parameters', maybe a default's)."""
        if self.build and str(spec.fmu) not in self._ensured:
            ensure_project_fmu(spec.fmu)
            self._ensured.add(str(spec.fmu))
        out: list[tuple[str, object, str]] = []
        where = f"robot {spec.robot!r}, "
        md = self.description(spec.fmu)[0]
        # a parameter's problem is the parameter's, at its own key (not the FMU's, maybe a default);
        # what is left depends on the FMU and the ports only, the same for a fleet's robots
        mapping = repr((str(spec.fmu), spec.ports))
        found = self._mappings.get(mapping)
        if found is None:
            said = check_plant_fmu(dataclasses.replace(spec, parameters={}, start=None), md)
            found = [message[len(where):] if message.startswith(where) else message for message in said]
            if all(message.startswith(where) for message in said):  # none names the robot: kept
                self._mappings[mapping] = found
        out += [(prefix + "fmu", fmu, message) for message in found]
        if md is not None and md.coSimulation is not None:
            for key, message in parameter_problems(spec, md):
                out.append((f"{prefix}parameters.{key}", spec.parameters[key], f"FMU {str(spec.fmu)!r}: {message}"))
            if spec.start is not None:
                for key, value, message in resolve_start(md, spec.start, prefix + "start_parameters")[1]:
                    out.append((key, value, f"FMU {str(spec.fmu)!r}: {message}"))
        return out

    def start(self, spec: PlantSpec):
        """None if the FMU cannot be read, else (((x, y) m or None, (x name, y name)) when its start
        parameters are known else None, the FMU's parameter start values by name)."""
        md, _ = self.description(spec.fmu)
        if md is None:
            return None
        ports = start_ports(spec, md)
        if ports is not None:
            pose = start_pose(spec, md)
            found = ((pose[0], pose[1]), (ports["x"].variable, ports["y"].variable)) if pose else (None, ())
            return found, {}
        return None, {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}


def load_scenario(source, *, base_dir=None, h: float | None = None, t_end: float | None = None,
                  check_fmus: bool = True, text: str | None = None, build_fmus: bool = True,
                  **overrides) -> Scenario:
    """Read and validate a scenario, its plant FMUs and its operators; return a
    :class:`~orchestrator.scenario.Scenario`, or raise ScenarioError listing every problem.

    ``source`` is a TOML file's path (``str`` or ``os.PathLike``; its relative paths are
    relative to its folder), or a dict with the keys and values ``tomllib`` would read from
    such a file (docs/scenario-files.md; tuples are taken as lists). For a dict the problems
    name the file ``<dict>``, its relative paths (a plant ``fmu`` without ``{fmus}``, a
    recorded operator's ``file``) are anchored at ``base_dir``, default the current
    directory, and :attr:`~orchestrator.scenario.Scenario.text` is the dict written as TOML.
    ``h`` (s) and ``t_end`` (s) override the scenario's values, and so does any other
    top-level key given in ``overrides`` (``output_interval=0.1``, ``isolation="process"``,
    ``start_delay=3.0``...) unless it is None. ``text`` is read instead of the file (whose
    folder still anchors relative paths); it and ``base_dir`` are for a file and for a dict
    only, respectively. ``check_fmus`` checks each plant FMU (its variables, causalities and
    units) while loading; ``check_fmus=False`` reads no FMU (the data and the operators are
    still checked). ``build_fmus=False`` never builds the project's own FMUs (``{fmus}/...``)
    that are missing or stale, as a run does first: ``lvca validate`` writes nothing.

    The ScenarioError lists every problem at once, each naming the file, the dotted key
    (``robots[1].v_max``) and the value, and saying what to do; it is raised too when the
    file cannot be read or is not valid TOML, or a dict holds a value TOML cannot (None, an
    object).
    """
    if isinstance(source, dict) and text is not None:
        raise TypeError("load_scenario: text is for a file; a dict is its own text")
    plants = PlantChecks(build=build_fmus) if check_fmus else None
    return parse_scenario(source, base_dir=base_dir, h=h, t_end=t_end, text=text, plants=plants,
                          sources=build_source, **overrides)
