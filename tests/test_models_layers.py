"""models/ is one-way: models.config at the bottom (nothing of the project), the LVCA FMU's
generator (models.lvca_fmu) and the reference runs (models.reference) on it, the build
(models.build) on top; nothing in models/ imports orchestrator/ or analysis/. Read from the
sources (module-level and lazy imports alike), so a new import that closes a circle fails here."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from models import build, lvca_fmu

MODELS = Path(__file__).resolve().parent.parent / "models"
#: what each module of models/ may import of the project (besides the standard library, numpy, fmpy)
ALLOWED = {
    "models": set(),
    "models.config": set(),
    "models.lvca_fmu": {"models.config"},
    "models.reference": {"models.config"},
    "models.build": {"models.config", "models.lvca_fmu", "models.reference", "models.paths"},
    "models.paths": set(),  # the FMU folder's rule, if it moves out of the build
}
PROJECT = ("models", "orchestrator", "analysis", "lvca", "tests", "bench")


def project_imports(source: str, module: str) -> set[str]:
    """The project modules ``source`` (the text of ``module``) imports, anywhere in it."""
    found = set()
    package = module if module == "models" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            # `from models import reference` imports the module models.reference
            names = [f"{base}.{a.name}" if base == "models" else base for a in node.names]
        else:
            continue
        found |= {n for n in names if n.split(".")[0] in PROJECT}
    return found


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every import cycle of ``graph`` (a module -> the modules it imports), each once."""
    found, seen = [], set()

    def walk(node: str, path: list[str]) -> None:
        for nxt in sorted(graph.get(node, ())):
            if nxt in path:
                cycle = path[path.index(nxt):]
                key = frozenset(cycle)
                if key not in seen:
                    seen.add(key)
                    found.append(cycle + [nxt])
            else:
                walk(nxt, path + [nxt])
    for start in sorted(graph):
        walk(start, [start])
    return found


def models_graph() -> dict[str, set[str]]:
    graph = {}
    for path in sorted(MODELS.glob("*.py")):
        module = "models" if path.stem == "__init__" else f"models.{path.stem}"
        graph[module] = project_imports(path.read_text(encoding="utf-8"), module)
    return graph


def test_the_checker_finds_a_circle_and_an_upward_import():
    assert project_imports("from models.build import fmu_path\n", "models.reference") == {"models.build"}
    assert project_imports("def f():\n    from models import reference\n", "models.build") == {"models.reference"}
    assert project_imports("from .config import MODELS_DIR\nimport numpy\n", "models.build") == {"models.config"}
    assert project_imports("from orchestrator.regress import departures\n", "models.x") == {"orchestrator.regress"}
    # the circle that models/ had: build <-> reference
    assert cycles({"models.build": {"models.reference"}, "models.reference": {"models.build"}}) == [
        ["models.build", "models.reference", "models.build"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_models_is_one_way():
    graph = models_graph()
    assert {"models.config", "models.lvca_fmu", "models.reference", "models.build"} <= set(graph)
    assert cycles(graph) == []
    for module, imports in graph.items():
        assert module in ALLOWED, f"{module}: a new module of models/; say in ALLOWED what it may import"
        assert imports <= ALLOWED[module], f"{module} imports {sorted(imports - ALLOWED[module])}"


@pytest.mark.parametrize("name", ["lvca_description", "lvca_config", "lvca_model_dir", "LVCA_GLOBALS",
                                  "LvcaVariable", "LVCA_MAX_OBSTACLES"])
def test_the_lvca_generator_lives_in_its_module(name):
    """The build defines none of the LVCA FMU's tables and descriptions; it uses (and re-exports
    for its callers) those of models.lvca_fmu."""
    defined = {n.name for n in ast.parse((MODELS / "build.py").read_text()).body
               if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    defined |= {t.id for n in ast.parse((MODELS / "build.py").read_text()).body if isinstance(n, ast.Assign)
                for t in n.targets if isinstance(t, ast.Name)}
    assert name not in defined and hasattr(lvca_fmu, name)
    if hasattr(build, name):
        assert getattr(build, name) is getattr(lvca_fmu, name)
