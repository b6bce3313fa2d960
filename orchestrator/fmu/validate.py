"""``lvca fmu validate``: fmpy's validation of an FMU, our checks of it as a robot plant, and a
load check that instantiates and initialises it as a run would, in a child process."""
from __future__ import annotations

import json
import math
import os
import queue
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import fmpy.validation
from fmpy.fmi1 import FMICallException
from fmpy.model_description import ModelDescription

from ..errors import FMUError
from ..units import COLUMN, Bus
from .description import read_description
from .info import default_spec
from .plant import STATUS, FMUPlant
from .ports import OUTPUT_ROLES, PlantSpec, Port, check_plant_fmu, mapping_warnings
from .sources import FMUCache


@dataclass
class Findings:
    """What validation found: problems (the FMU cannot serve) and warnings (it can, but see)."""

    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def fmpy_findings(path: Path) -> Findings:
    """fmpy's validation of the model description, its ModelStructure complaints as warnings.

    Why warnings: FMI 2.0 (section 2.2.8, ModelStructure) requires <InitialUnknowns> to list
    every output with initial = "approx" or "calculated", which is the default of a
    continuous output, so an FMU that omits them (pythonfmu 0.7 does) has a non-conformant
    description, and fmpy is right to say so. But ModelStructure only declares dependencies,
    which an importer may use to solve algebraic loops between FMUs during initialisation or
    to order its calls; lvca reads none of it (each plant is initialised alone, then its
    outputs are read, and its inputs are set before each doStep), so these defects cannot
    change a run. They are reported as warnings about the description; the load check says
    whether the FMU runs.
    """
    every = fmpy.validation.validate_fmu(str(path))
    try:
        fmpy.read_model_description(str(path), validate=True, validate_variable_names=True,
                                    validate_model_structure=False)
        other = []
    except Exception as exc:  # fmpy's ValidationError holds the list, others are one problem
        other = list(getattr(exc, "problems", [str(exc)]))
    structure = [p for p in every if p not in other]
    return Findings([f"fmpy validation: {p}" for p in other],
                    [f"fmpy validation: {p} The model description breaks FMI's ModelStructure rules "
                     "(FMI 2.0: section 2.2.8); lvca reads no ModelStructure, so a run is not affected, "
                     "but stricter importers may refuse the FMU: report it to its exporter" for p in structure])


def validate_plant(path: Path, spec: PlantSpec | None = None, *, load: bool = True,
                   h: float = 0.01) -> Findings:
    """fmpy's validation of the FMU, our checks of it as a robot plant, and a load check.

    The load check (see :func:`load_check_isolated`) instantiates the FMU as a run
    would, sets the robot's parameters, initialises it at t = 0 with step ``h`` (s),
    reads its outputs once, then terminates and frees it, in a child process so
    that a crash of the FMU is reported rather than taking validate down. It runs
    when the mapping checks found nothing (``load=False`` skips it).
    """
    path = Path(path)
    md, problems = read_description(path)
    if md is None:
        return Findings(problems)
    found = fmpy_findings(path)
    spec = spec or default_spec(path)
    mapping = check_plant_fmu(spec, md)
    found.problems += mapping
    found.warnings += mapping_warnings(spec, md)
    if not load:
        return found
    if mapping:
        found.problems.append(f"FMU {str(path)!r}: not loaded; fix the problems above first")
    else:
        found.problems += load_check_isolated(spec, h=h)
    return found


def validate_plant_fmu(path: Path, spec: PlantSpec | None = None, *, load: bool = True,
                       h: float = 0.01) -> list[str]:
    """The problems of :func:`validate_plant` (its warnings dropped)."""
    return validate_plant(path, spec, load=load, h=h).problems


# ---- loading an FMU to validate it ---------------------------------------------

#: s, how long validate's child process may take to load, instantiate and initialise an FMU.
LOAD_CHECK_TIMEOUT = 60.0


def load_check(spec: PlantSpec, h: float = 0.01, t0: float = 0.0) -> list[str]:
    """Load ``spec.fmu`` as a run does and report why it cannot be used, in this process.

    Goes through :class:`FMUPlant` on a one-robot bus: extract, load the binary,
    instantiate, set ``spec.parameters``, initialise at ``t0`` (s) with step ``h`` (s),
    read the outputs once (they must be finite), then terminate and free. Each
    problem names the FMU file, the FMI call, the FMU's own log line and what to do.
    A crash of the FMU's code takes this process down: see :func:`load_check_isolated`.
    """
    cwd = os.getcwd()
    cache = FMUCache()
    plant = None
    try:
        try:
            unzip, md = cache.get(spec.fmu)
        except FMUError as exc:
            return [str(exc)]
        except Exception as exc:  # fmpy raises bare exceptions for unreadable archives
            return [f"FMU {str(spec.fmu)!r}: could not be extracted ({exc}); export it again"]
        plant = FMUPlant(spec, 0, unzip, md)
        bus = Bus([spec.robot])
        try:
            plant.start(bus, h, t0)
            plant.read(0)
        except FMUError as exc:
            return [_load_problem(spec, md, plant, exc)]
        bad = [r for r in OUTPUT_ROLES if r in plant.ports
               and not math.isfinite(bus.data[0, COLUMN[r]])]
        if bad:
            names = ", ".join(f"{r} ({plant.ports[r].variable})" for r in bad)
            return [f"FMU {str(spec.fmu)!r} (robot {spec.robot!r}): {_get_call(md)} after "
                    f"initialisation at t = {t0:g} s returned non-finite outputs: {names} = "
                    f"{[float(bus.data[0, COLUMN[r]]) for r in bad]}. FMU log: {_log_text(plant)}. "
                    "What to do: check the robot's parameters (robots.parameters) and the FMU's "
                    "initial equations; a run would stop at its first step"]
        return []
    finally:
        if plant is not None:
            plant.stop()
        os.chdir(cwd)  # fmpy leaves the binary's folder as the cwd when loading it fails
        cache.close()


def _get_call(md: ModelDescription) -> str:
    return "fmi3GetFloat64" if md.fmiVersion.startswith("3") else "fmi2GetReal"


def _log_text(plant: FMUPlant) -> str:
    return "; ".join(plant.log) if plant.log else "no log message"


def _load_problem(spec: PlantSpec, md: ModelDescription, plant: FMUPlant, exc: FMUError) -> str:
    """One problem for an FMUError of FMUPlant.start or read: the call, the log, what to do."""
    fmi3 = md.fmiVersion.startswith("3")
    cause = exc.__cause__
    # the extracted copy is a temporary folder: name the file inside the FMU instead
    detail = (str(cause) if cause is not None else str(exc)).replace(f"{plant.unzip_dir}{os.sep}", "")
    if isinstance(cause, FMICallException):
        call = f"{cause.function} returned {STATUS.get(cause.status, cause.status)}"
        detail = ""  # fmpy's text says the same
        if "Initialization" in cause.function or "SetupExperiment" in cause.function:
            advice = ("the FMU refused to initialise with these parameters: check robots.parameters "
                      "against the FMU's documentation")
        elif "SetReal" in cause.function or "SetFloat64" in cause.function:
            advice = ("the FMU refused a parameter value: correct it in robots.parameters of the "
                      "scenario (the FMU's log line says which value and why)")
        else:
            advice = "the FMU failed before the first step; its log line says why"
    elif "shared library" in detail:
        call = "loading the shared library (dlopen)"
        advice = (f"the binary is damaged or not built for this platform ({fmpy.platform}): export "
                  "or build the FMU again (for our models: python -m models.build --force)")
    elif "instantiate" in detail.lower():
        call = "fmi3InstantiateCoSimulation" if fmi3 else "fmi2Instantiate"
        advice = ("the FMU refused to be instantiated; a GUID (instantiation token) mismatch means "
                  "modelDescription.xml and the binary come from different builds: export the FMU "
                  "again instead of editing it")
    elif cause is None:  # FMUPlant.read: the status of the get call
        call = _get_call(md)
        advice = "the FMU cannot deliver its outputs after initialisation; its log line says why"
    else:
        call = "loading and initialising it"
        advice = "see the message and the FMU's log"
    what = f"{call} failed: {detail.rstrip('.')}" if detail else call
    return (f"FMU {str(spec.fmu)!r} (robot {spec.robot!r}): {what}. "
            f"FMU log: {_log_text(plant)}. What to do: {advice}")


def load_check_isolated(spec: PlantSpec, h: float = 0.01,
                        timeout: float = LOAD_CHECK_TIMEOUT) -> list[str]:
    """:func:`load_check` in a child Python process, so that an FMU that crashes (SIGSEGV,
    SIGABRT) or hangs while it is loaded or initialised is reported as a problem, with
    the signal and the last lines the process wrote, instead of ending the caller.

    ``timeout`` in s. The child is this interpreter with this package on its path.
    """
    try:
        child = subprocess.run(_CHILD, input=json.dumps(_request(spec, h)), capture_output=True, text=True,
                               timeout=timeout, env=_child_env())
    except subprocess.TimeoutExpired:
        return [_hung(spec, timeout)]
    lines = child.stdout.strip().splitlines()
    if child.returncode == 0 and lines:
        return json.loads(lines[-1])
    return [_died(spec, child.returncode, child.stderr)]


def load_check_isolated_many(specs: list[PlantSpec], h: float = 0.01,
                             timeout: float = LOAD_CHECK_TIMEOUT) -> list[list[str]]:
    """:func:`load_check_isolated` of several plants in one child process (one interpreter
    start, not one per plant, as a run loads them all in one process): the problems of each
    spec, in order.

    The child reports each plant as it is done; one that crashes the child, or takes more
    than ``timeout`` s, gets the problem :func:`load_check_isolated` would give, and the
    plants after it are checked in a new child.
    """
    results: list[list[str]] = []
    while len(results) < len(specs):
        results += _load_batch(specs[len(results):], h, timeout)
    return results


def _load_batch(specs: list[PlantSpec], h: float, timeout: float) -> list[list[str]]:
    """The problems of the first specs, at least one: all of them, or those done before the
    one that ended or hung the child, and that one's."""
    child = subprocess.Popen(_CHILD, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env=_child_env())
    lines: queue.Queue = queue.Queue()
    said: list[str] = []

    def read_results() -> None:
        for line in child.stdout:
            lines.put(line)
        lines.put(None)

    # stderr drained apart, so that an FMU's chatter cannot fill the pipe and stall the child
    readers = [threading.Thread(target=read_results, daemon=True),
               threading.Thread(target=lambda: said.extend(child.stderr), daemon=True)]
    for reader in readers:
        reader.start()
    try:
        child.stdin.write(json.dumps([_request(spec, h) for spec in specs]))
        child.stdin.close()
    except OSError:  # the child died before reading: its exit status says why
        pass
    results: list[list[str]] = []
    hung = False
    while len(results) < len(specs):
        try:
            line = lines.get(timeout=timeout)
        except queue.Empty:
            child.kill()
            hung = True
            break
        if line is None:
            break
        results.append(json.loads(line))
    child.wait()
    for reader in readers:
        reader.join()
    if hung:
        results.append([_hung(specs[len(results)], timeout)])
    elif len(results) < len(specs):
        results.append([_died(specs[len(results)], child.returncode, "".join(said))])
    return results


#: the child process of the load checks: this interpreter, faulthandler on
_CHILD = [sys.executable, "-X", "faulthandler", "-c",
          "import sys; from orchestrator.fmu.validate import _load_check_child; sys.exit(_load_check_child())"]


def _request(spec: PlantSpec, h: float) -> dict:
    return {"robot": spec.robot, "fmu": os.fspath(Path(spec.fmu).resolve()), "h": h,
            "parameters": {k: float(v) for k, v in spec.parameters.items()},
            "ports": {r: [p.variable, p.scale] for r, p in spec.ports.items()}}


def _child_env() -> dict:
    """This environment, with this package on the child's path."""
    package_root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    return env


def _hung(spec: PlantSpec, timeout: float) -> str:
    return (f"FMU {str(spec.fmu)!r} (robot {spec.robot!r}): loading, instantiating and initialising it did not "
            f"finish within {timeout:g} s; the FMU hangs there. What to do: report it to the FMU's exporter")


def _died(spec: PlantSpec, returncode: int, stderr: str) -> str:
    """The problem of a child that ``returncode`` ended while it loaded ``spec``; ``stderr`` its output."""
    where = f"FMU {str(spec.fmu)!r} (robot {spec.robot!r})"
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        how = f"crashed the process ({name})"
    else:
        how = f"ended the process with exit status {returncode}"
    # stderr holds what the FMU wrote, then faulthandler's stack (most recent call first)
    said, _, stack = stderr.partition("Fatal Python error")
    said = " | ".join(line.strip() for line in said.strip().splitlines()[-5:] if line.strip())
    frames = [line.strip() for line in stack.splitlines() if line.strip().startswith("File ")][:3]
    in_call = f" In: {' <- '.join(frames)}." if frames else ""
    return (f"{where}: the FMU {how} while it was loaded, instantiated, given its parameters or "
            f"initialised (a run would die the same way). Its last output: {said or 'none'}.{in_call} "
            "What to do: the FMU's binary is faulty; report it to its exporter, or rebuild it")


def _load_check_child() -> int:
    """Entry point of the load checks' child: a request (or a list of them) as JSON on stdin,
    the problems of each as one JSON line on stdout, written as soon as it is done."""
    requests = json.loads(sys.stdin.read())
    for request in requests if isinstance(requests, list) else [requests]:
        spec = PlantSpec(robot=request["robot"], fmu=Path(request["fmu"]),
                         ports={r: Port(r, v, s) for r, (v, s) in request["ports"].items()},
                         parameters=request["parameters"])
        problems = load_check(spec, h=request["h"])
        print(json.dumps(problems), flush=True)
    return 0
