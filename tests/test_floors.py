"""The floors of the house run one way (docs/architecture.md): an import checker over the sources.

Every import of every ``.py`` of lvca/, orchestrator/, analysis/ and models/ counts, at module
level and inside functions (lazy) alike, and so does ``importlib.import_module("a.b")`` with a
literal name. The checks:

1. ``orchestrator/scenario/`` (the data model) imports only the standard library, numpy,
   ``lvca``, ``orchestrator.errors``, ``models.paths`` (the ``{fmus}`` folder's rule, which
   imports nothing of the project) and its own modules;
2. ``lvca`` imports nothing of orchestrator, analysis or models;
3. nothing imports ``orchestrator.cli`` but ``orchestrator.cli`` itself and ``__main__`` shims;
4. the orchestrator imports nothing of ``analysis`` (floor 4) but from ``orchestrator.cli``, the
   top floor, whose ``lvca analyze`` and ``lvca study`` hand over to it;
5. no import cycle between rooms: a room is a subpackage of a top-level package
   (``orchestrator.sweep``) or a top-level module in it (``orchestrator.run``, ``models.build``),
   so a circle inside one room (``sweep/config`` <-> ``sweep/fleet``) does not count.

No exceptions are listed: the house is one-way. The checker itself is tested on small synthetic
trees, so that it can fail; and ``filter.braking = "auto"``, which once reached up into the
analysis, runs through ``lvca run`` with ``analysis`` unimportable.
"""
from __future__ import annotations

import ast
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("lvca", "orchestrator", "analysis", "models")

#: What the data model may import (besides the standard library): a module or package and all below it.
#: models.paths (the {fmus} folder's rule) imports nothing of the project.
SCENARIO_MAY_IMPORT = ("numpy", "lvca", "orchestrator.errors", "orchestrator.scenario", "models.paths")


@dataclass(frozen=True)
class Import:
    """One import: the importing module, the module it names, where (file:line)."""

    source: str
    target: str
    file: str
    line: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.source} imports {self.target}"


def find_modules(root: Path, packages=PACKAGES) -> dict[str, Path]:
    """Module name -> file, for every .py (and compiled module) under ``root/<package>`` (a package is
    its __init__.py)."""
    out: dict[str, Path] = {}
    for package in packages:
        for dirpath, dirnames, filenames in os.walk(root / package):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__" and not d.startswith("."))
            for filename in sorted(filenames):
                path = Path(dirpath) / filename
                parts = list(path.relative_to(root).parent.parts)
                if filename.endswith(".py"):
                    if filename != "__init__.py":
                        parts.append(filename[:-3])
                    out[".".join(parts)] = path
                elif filename.endswith((".so", ".pyd")):  # a compiled module (lvca._kernel): a module, not read
                    out.setdefault(".".join(parts + [filename.split(".")[0]]), path)
    return out


def _literal_import_module(node: ast.Call) -> str | None:
    """The module of ``importlib.import_module("a.b")`` (or ``import_module("a.b")``), if a literal."""
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else None
    if name == "import_module" and node.args and isinstance(node.args[0], ast.Constant) \
            and isinstance(node.args[0].value, str) and not node.args[0].value.startswith("."):
        return node.args[0].value
    return None


def imports_of(name: str, path: Path, modules: dict[str, Path], root: Path) -> list[Import]:
    """Every import in the module ``name`` (file ``path``), module level or not, its target
    resolved to the module it names: ``from .x import y`` is ``<package>.x.y`` when that is a
    module, else ``<package>.x``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    where = str(path.relative_to(root))
    found: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [Import(name, alias.name, where, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                found.append(Import(name, sub if sub in modules else module, where, node.lineno))
        elif isinstance(node, ast.Call) and (target := _literal_import_module(node)):
            found.append(Import(name, target, where, node.lineno))
    return found


def all_imports(root: Path, packages=PACKAGES) -> list[Import]:
    modules = find_modules(root, packages)
    return [i for name, path in modules.items() if path.suffix == ".py" for i in imports_of(name, path, modules, root)]


def _under(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def scenario_violations(imports: list[Import]) -> list[Import]:
    """Imports of orchestrator/scenario/ of anything but the standard library and what it may import."""
    return [i for i in imports if _under(i.source, "orchestrator.scenario")
            and i.target.split(".")[0] not in sys.stdlib_module_names
            and not any(_under(i.target, allowed) for allowed in SCENARIO_MAY_IMPORT)]


def lvca_violations(imports: list[Import]) -> list[Import]:
    """Imports by lvca of orchestrator, analysis or models."""
    return [i for i in imports if _under(i.source, "lvca")
            and any(_under(i.target, p) for p in ("orchestrator", "analysis", "models"))]


def cli_violations(imports: list[Import]) -> list[Import]:
    """Imports of orchestrator.cli by anything but orchestrator.cli itself and __main__ shims."""
    return [i for i in imports if _under(i.target, "orchestrator.cli") and not _under(i.source, "orchestrator.cli")
            and i.source.rpartition(".")[2] != "__main__"]


def core_violations(imports: list[Import]) -> list[Import]:
    """Imports of ``analysis`` by the orchestrator outside ``orchestrator.cli`` (the top floor)."""
    return [i for i in imports if _under(i.source, "orchestrator") and not _under(i.source, "orchestrator.cli")
            and _under(i.target, "analysis")]


def room(module: str) -> str:
    """``orchestrator.sweep.config`` -> ``orchestrator.sweep``; ``orchestrator.run`` stays; a package itself is its room."""
    return ".".join(module.split(".")[:2])


def room_cycles(imports: list[Import], packages=PACKAGES, ignore=frozenset()) -> list[tuple[frozenset[str], list[Import]]]:
    """Each cycle between rooms: (the rooms of one strongly connected component, one circle
    through them as the imports that make it). The imports (source, target) in ``ignore`` and
    those of ``__main__`` shims (which may import the command line) are left out."""
    edges: dict[str, dict[str, Import]] = {}
    for i in imports:
        a, b = room(i.source), room(i.target)
        if (a != b and b.split(".")[0] in packages and (i.source, i.target) not in ignore
                and i.source.rpartition(".")[2] != "__main__"):
            edges.setdefault(a, {}).setdefault(b, i)
    # Tarjan's strongly connected components, iteratively
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = 0
    for start in sorted(set(edges) | {b for e in edges.values() for b in e}):
        if start in index:
            continue
        work = [(start, iter(sorted(edges.get(start, {}))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, {})))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    top = stack.pop()
                    on_stack.discard(top)
                    component.append(top)
                    if top == node:
                        break
                if len(component) > 1:
                    components.append(sorted(component))
    out = []
    for component in components:
        members = set(component)
        # one circle: a shortest path back from the first room to itself, inside the component
        first = component[0]
        previous: dict[str, str] = {}
        frontier, seen, end = [first], {first}, None
        while frontier and end is None:
            nxt = []
            for a in frontier:
                for b in sorted(edges.get(a, {})):
                    if b == first:
                        end = a
                        break
                    if b in members and b not in seen:
                        seen.add(b)
                        previous[b] = a
                        nxt.append(b)
                if end is not None:
                    break
            frontier = nxt
        path = [end]
        while path[-1] != first:
            path.append(previous[path[-1]])
        path.reverse()
        circle = [edges[a][b] for a, b in zip(path, path[1:] + [first])]
        out.append((frozenset(component), circle))
    return out


def _report(what: str, found: list[Import]) -> str:
    return f"{what}:\n" + "\n".join(f"  {i}" for i in dict.fromkeys(found))  # once per line and target


def _cycles_report(cycles) -> str:
    lines = []
    for rooms, circle in cycles:
        lines.append("  " + " -> ".join([room(i.source) for i in circle] + [room(circle[0].source)]) + ":")
        lines += [f"    {i}" for i in circle]
    return "\n".join(lines)


# --------------------------------------------------------------------------
# The house
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def imports() -> list[Import]:
    return all_imports(ROOT)


def test_the_scenario_data_model_imports_nothing_above_it(imports):
    assert any(_under(i.source, "orchestrator.scenario") for i in imports)  # it was read
    found = scenario_violations(imports)
    assert not found, _report("orchestrator/scenario/ may import only the standard library, "
                              f"{', '.join(SCENARIO_MAY_IMPORT)}; hand it the rest from above", found)


def test_lvca_imports_nothing_of_the_orchestrator(imports):
    found = lvca_violations(imports)
    assert not found, _report("lvca/ is floor 1 and imports none of orchestrator, analysis, models", found)


def test_nothing_imports_the_command_line(imports):
    found = cli_violations(imports)
    assert not found, _report("orchestrator.cli is the top floor: only it and __main__ shims import it", found)


def test_the_orchestrator_imports_nothing_of_the_analysis(imports):
    assert any(_under(i.target, "analysis") for i in imports)  # orchestrator.cli's are seen
    found = core_violations(imports)
    assert not found, _report("analysis/ is floor 4: of the orchestrator only orchestrator.cli imports it; "
                              "move what the core needs of it down (orchestrator/avoidance/measure/ holds the "
                              "braking measurement)", found)


def test_no_import_cycle_between_rooms(imports):
    cycles = room_cycles(imports)
    assert not cycles, ("import cycles between rooms (a room imports, through others, itself):\n"
                        + _cycles_report(cycles))


def test_fmus_folder_is_the_folder_models_build_builds_in(tmp_path, monkeypatch):
    """orchestrator/scenario/fmus.py decides ``{fmus}`` without models.build: by models.paths'
    rule, the one models.build.output_dir builds in, in a checkout, with $LVCA_FMU_DIR, and installed."""
    from models import build
    from orchestrator.scenario import fmus

    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("LVCA_FMU_DIR", raising=False)
    assert fmus.REPO_DIR == build.REPO_DIR and fmus.fmus_folder() == build.output_dir() == ROOT / "fmus"
    for value in ("~/mine", str(tmp_path / "chosen"), ""):
        monkeypatch.setenv("LVCA_FMU_DIR", value)
        assert fmus.fmus_folder() == build.output_dir()
    monkeypatch.delenv("LVCA_FMU_DIR")
    monkeypatch.setattr(build, "REPO_DIR", tmp_path / "site-packages")  # installed: no pyproject.toml
    monkeypatch.setattr(fmus, "REPO_DIR", tmp_path / "site-packages")
    for platform in ("linux", "darwin", "win32"):
        monkeypatch.setattr(sys, "platform", platform)
        monkeypatch.setenv("LOCALAPPDATA", str(tmp_path / "local"))
        assert fmus.fmus_folder() == build.output_dir() != ROOT / "fmus", platform
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")
    assert fmus.fmus_folder() == build.output_dir() == tmp_path / "home" / ".cache" / "lvca-cosim" / "fmus"


# The data model parses a foreign plant's scenario with the floors above it unimportable, in a
# child process: the standard library, numpy, lvca, orchestrator.errors and models.paths are all it has.
_BLOCKED = ("fmpy", "models.build", "models.config", "models.lvca_fmu", "models.reference", "analysis",
            "orchestrator.fmu", "orchestrator.operators", "orchestrator.load", "orchestrator.units",
            "orchestrator.cli", "orchestrator.run", "orchestrator.regress", "orchestrator.sweep")
_CHILD = """
import json, sys
BLOCKED = {blocked!r}

class Refuse:
    def find_spec(self, name, path=None, target=None):
        if any(name == b or name.startswith(b + ".") for b in BLOCKED):
            raise ImportError(f"{{name}} is above the data model")
        return None

sys.meta_path.insert(0, Refuse())
from orchestrator.scenario import parse_scenario
sc = parse_scenario(sys.argv[1])
r = sc.robots[0]
print(json.dumps({{"fmu": str(r.plant.fmu), "ports": {{k: p.variable for k, p in r.plant.ports.items()}},
                  "start": {{k: p.variable for k, p in r.plant.start.items()}}, "parameters": r.plant.parameters,
                  "operator": r.operator, "source": r.source is None, "h": sc.h,
                  "loaded": sorted(m for m in sys.modules if m.startswith(("orchestrator", "fmpy", "models")))}}))
"""


def _skid_scenario(path: Path, fmu: Path, extra: str = "", parameters: str = "init_heading = 90.0") -> Path:
    from tests._foreign_fmus import SKID_PORTS

    path.write_text("\n".join([
        f'name = "{path.stem}"', "t_end = 0.2", "h = 0.01", "[filter]", 'variant = "paper"',
        "[[robots]]", 'name = "skid"', f'fmu = "{fmu.name}"', extra,
        'start_parameters = { x = "init_x", y = "init_y", theta = "init_heading" }',
        "[robots.ports]", SKID_PORTS, "[robots.parameters]", "init_x = 1.0", parameters,
        "[robots.operator]", 'type = "scripted"', "v_ref = 1.0", "omega_ref = 0.0", ""]), encoding="utf-8")
    return path


def test_the_data_model_parses_a_foreign_plant_s_scenario_with_nothing_above_it(tmp_path):
    """SkidBot (FMI 3.0, km/h, deg, init_x/init_y/init_heading) parsed by orchestrator.scenario in a
    process where fmpy, models (but models.paths), analysis and the floors above the data model cannot be imported;
    then ``lvca validate`` (the loader with the FMU checks and operators handed in) reports the
    data's problem and the FMU's in one list, as before the split."""
    import json
    import subprocess

    from tests._foreign_fmus import skidbot

    fmu = skidbot(tmp_path / "SkidBot.fmu")
    sc = _skid_scenario(tmp_path / "skid.toml", fmu)
    child = subprocess.run([sys.executable, "-c", _CHILD.format(blocked=_BLOCKED), str(sc)], cwd=tmp_path,
                           capture_output=True, text=True, timeout=120,
                           env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert child.returncode == 0, child.stderr
    got = json.loads(child.stdout)
    assert got["fmu"] == str(fmu.resolve()) and got["h"] == 0.01
    assert got["ports"] == {"v_ref": "u_speed", "omega_ref": "u_turn", "x": "px", "y": "py", "theta": "yaw_deg",
                            "v": "fwd_speed"}
    assert got["start"] == {"x": "init_x", "y": "init_y", "theta": "init_heading"}
    assert got["parameters"] == {"init_x": 1.0, "init_heading": 90.0}  # in the FMU's own units (deg)
    assert got["operator"]["type"] == "scripted" and got["source"]  # kept as written: no source built here
    assert not [m for m in got["loaded"] if any(m == b or m.startswith(b + ".") for b in _BLOCKED)]

    bad = _skid_scenario(tmp_path / "bad.toml", fmu, extra="v_max = -1.0", parameters="init_hedding = 90.0")
    result = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", "--no-load", str(bad)],
                            cwd=tmp_path, capture_output=True, text=True, timeout=120,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert result.returncode == 2, result.stdout + result.stderr
    assert "2 problem(s) in the scenario" in result.stderr, result.stderr
    assert f"{bad}: robots[0].v_max = -1.0: robot 'skid' (the 1st robot): must be >= 0.0 m/s" in result.stderr
    assert (f"{bad}: robots[0].parameters.init_hedding = 90.0: robot 'skid' (the 1st robot): FMU "
            f"{str(fmu.resolve())!r}: ") in result.stderr and "did you mean 'init_heading'?" in result.stderr


_RUN_CHILD = """
import sys

class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name == "analysis" or name.startswith("analysis."):
            raise ImportError(f"{{name}}: analysis/ is floor 4, above the run")
        return None

sys.meta_path.insert(0, Refuse())
from orchestrator.cli import main
status = main(sys.argv[1:])
assert not [m for m in sys.modules if m == "analysis" or m.startswith("analysis.")]
sys.exit(status)
"""


def test_auto_braking_runs_through_lvca_run_with_the_analysis_unimportable(tmp_path):
    """``filter.braking = "auto"`` measures a foreign plant (SkidBot: FMI 3.0, km/h, deg,
    init_x/init_y/init_heading) at start-up in a process where ``analysis`` cannot be imported:
    the measurement is the orchestrator's (orchestrator/avoidance/measure/), whose cache entry is
    the one the analysis names (``analysis.braking.cache_key``, the same function)."""
    import json
    import subprocess

    from analysis.braking import BrakingModel, cache_key
    from orchestrator.load import load_scenario
    from tests._foreign_fmus import SKID_PORTS, skidbot

    fmu = skidbot(tmp_path / "SkidBot.fmu")
    scenario = tmp_path / "skid_auto.toml"
    scenario.write_text("\n".join([
        'name = "skid_auto"', "t_end = 0.3", "h = 0.01", "[filter]", 'variant = "safe"', 'braking = "auto"',
        "[[robots]]", 'name = "skid"', f'fmu = "{fmu.name}"', "v_max = 0.5", "safety_radius = 0.31",
        'start_parameters = { x = "init_x", y = "init_y", theta = "init_heading" }',
        "[robots.ports]", SKID_PORTS, "[robots.parameters]", "init_x = 1.0", "init_heading = 90.0",
        "[robots.operator]", 'type = "scripted"', "v_ref = 0.3", "omega_ref = 0.0", ""]), encoding="utf-8")
    cache = tmp_path / "cache"
    out = tmp_path / "run"
    child = subprocess.run([sys.executable, "-c", _RUN_CHILD, "run", str(scenario), "--out", str(out), "--quiet"],
                           cwd=tmp_path, capture_output=True, text=True, timeout=300,
                           env={**os.environ, "PYTHONPATH": str(ROOT), "LVCA_CACHE_DIR": str(cache)})
    assert child.returncode == 0, child.stdout + child.stderr
    assert (out / "summary.json").exists()
    # the radius is below the measured model's recommendation: the note says so, naming "auto"
    assert "robot 'skid': safety_radius = 0.31 m is below the" in child.stderr, child.stderr
    assert "(filter.braking = 'auto')" in child.stderr
    sc = load_scenario(scenario)
    entry = cache / f"{cache_key(sc, sc.robots[0])}.json"
    assert sorted(p.name for p in cache.iterdir()) == [entry.name]
    model = BrakingModel.from_json(json.loads(entry.read_text(encoding="utf-8")), str(entry))
    assert model.lag_s >= 0.0 and model.decel_m_s2 > 0.0


# --------------------------------------------------------------------------
# The checker, on synthetic trees
# --------------------------------------------------------------------------

def _tree(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def test_the_checker_finds_an_upward_import_a_lazy_one_and_a_cycle(tmp_path):
    _tree(tmp_path, {
        "lvca/__init__.py": "import numpy\n",
        "lvca/kernel.py": "def f():\n    from orchestrator import units\n",          # lazy, upward
        "orchestrator/__init__.py": "",
        "orchestrator/errors.py": "",
        "orchestrator/units.py": "",
        "orchestrator/run.py": "from .sweep import config\n",
        "orchestrator/scenario/__init__.py": "from . import plant\nfrom .plant import Port\n",
        "orchestrator/scenario/plant.py": "import math\nimport numpy as np\nfrom ..errors import E\nfrom ..units import U\n",
        "orchestrator/scenario/load.py": "import lvca\n\ndef g():\n    from ..fmu.ports import check\n",
        "orchestrator/scenario/doc.py": "import importlib\nimportlib.import_module('orchestrator.regress')\n",
        "orchestrator/fmu/__init__.py": "",
        "orchestrator/fmu/ports.py": "from ..scenario.plant import Port\n",
        "orchestrator/regress/__init__.py": "",
        "orchestrator/sweep/__init__.py": "",
        "orchestrator/sweep/config.py": "from . import fleet\n",
        "orchestrator/sweep/fleet.py": "from .config import X\nfrom ..run import simulate\n",  # room cycle via run
        "orchestrator/cli/__init__.py": "",
        "orchestrator/cli/run.py": "from . import common\nfrom ..sweep import config\n",
        "orchestrator/sweep/__main__.py": "from ..cli import main\n",  # a shim: no circle cli -> sweep -> cli
        "orchestrator/cli/common.py": "",
        "orchestrator/cli/__main__.py": "from . import main\n",
        "orchestrator/__main__.py": "from .cli import main\n",
        "analysis/__init__.py": "",
        "analysis/report.py": "from orchestrator.cli.common import x\n",
        "orchestrator/avoidance/__init__.py": "",
        "orchestrator/avoidance/braking.py": "import importlib\n\ndef auto():\n    importlib.import_module('analysis.braking')\n",
        "orchestrator/cli/analyze.py": "def analyze():\n    from analysis.cli import main\n",  # the top floor may
        "models/__init__.py": "",
    })
    imports = all_imports(tmp_path)
    assert {(i.source, i.target) for i in scenario_violations(imports)} == {
        ("orchestrator.scenario.load", "orchestrator.fmu.ports"),
        ("orchestrator.scenario.doc", "orchestrator.regress"),
        ("orchestrator.scenario.plant", "orchestrator.units"),  # the bus is above the data model
    }
    assert [(i.source, i.target, i.line) for i in core_violations(imports)] == [
        ("orchestrator.avoidance.braking", "analysis.braking", 4)]
    assert [(i.source, i.target, i.line) for i in lvca_violations(imports)] == [
        ("lvca.kernel", "orchestrator.units", 2)]
    assert [(i.source, i.target) for i in cli_violations(imports)] == [("analysis.report", "orchestrator.cli.common")]
    cycles = room_cycles(imports)  # the circle inside orchestrator.sweep and the __main__ shims do not count
    assert sorted(sorted(rooms) for rooms, _ in cycles) == [["orchestrator.fmu", "orchestrator.scenario"],
                                                           ["orchestrator.run", "orchestrator.sweep"]]
    report = _cycles_report(cycles)
    assert "orchestrator.run -> orchestrator.sweep -> orchestrator.run" in report
    assert "orchestrator/sweep/fleet.py:2: orchestrator.sweep.fleet imports orchestrator.run" in report
    assert "orchestrator/scenario/load.py:4: orchestrator.scenario.load imports orchestrator.fmu.ports" in report
    left = room_cycles(imports, ignore={("orchestrator.sweep.fleet", "orchestrator.run")})
    assert [rooms for rooms, _ in left] == [frozenset({"orchestrator.fmu", "orchestrator.scenario"})]


def test_the_checker_passes_a_one_way_tree_and_finds_a_longer_circle(tmp_path):
    files = {
        "lvca/__init__.py": "",
        "orchestrator/__init__.py": "",
        "orchestrator/a.py": "from . import b\n",
        "orchestrator/b.py": "from .c import x\n",
        "orchestrator/c.py": "import os\n",
    }
    _tree(tmp_path, files)
    imports = all_imports(tmp_path)
    assert room_cycles(imports) == [] and not scenario_violations(imports) and not lvca_violations(imports)
    (tmp_path / "orchestrator" / "c.py").write_text("def late():\n    import orchestrator.a\n", encoding="utf-8")
    cycles = room_cycles(all_imports(tmp_path))
    assert len(cycles) == 1 and cycles[0][0] == frozenset({"orchestrator.a", "orchestrator.b", "orchestrator.c"})
    assert [(i.source, i.target) for i in cycles[0][1]] == [
        ("orchestrator.a", "orchestrator.b"), ("orchestrator.b", "orchestrator.c"), ("orchestrator.c", "orchestrator.a")]
