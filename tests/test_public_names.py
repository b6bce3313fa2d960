"""A package takes from another only its public names (issue 23, "the house"): NH-ORCA uses
lvca.orca's half-planes, linear programs and checks by the names lvca.orca exports, not by its
private helpers; in the orchestrator, the LVCA block takes the bus columns by ``units.COLUMN``,
the bus its C loops by ``operators.load_compiled``, a study's trials their progress line by
``progress.LateProgress``. Read from the sources (ast), so nothing is imported.

Inside one package a module may use its siblings' private names (lvca/orca/lp.py takes
``_violation`` from lvca/orca/vectors.py); across packages it may not. A private submodule
(``lvca._orca``, the C extension) is a module, not a private name, and is allowed.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _package(parts: list[str]) -> list[str]:
    """The package that holds the module of dotted ``parts`` (a package holds itself)."""
    return parts if (ROOT.joinpath(*parts) / "__init__.py").exists() else parts[:-1]


def _is_module(package: list[str], name: str) -> bool:
    folder = ROOT.joinpath(*package)
    return (folder / f"{name}.py").exists() or (folder / name).is_dir() or any(folder.glob(f"{name}.*.so"))


def private_imports(top: str) -> list[str]:
    """``file:line: module.name`` for every private name imported from another package."""
    found = []
    for path in sorted((ROOT / top).rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        own = parts[:-1]  # the package of the module (of an __init__: the package itself)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                base = own[: len(own) - node.level + 1]
                target = base + (node.module.split(".") if node.module else [])
            else:
                target = node.module.split(".")
            for alias in node.names:
                name = alias.name
                if not name.startswith("_") or name.startswith("__") or _is_module(target, name):
                    continue
                if _package(target) != own:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {'.'.join(target)}.{name}")
    return found


@pytest.mark.parametrize("top", ["lvca", "orchestrator", "analysis"])
def test_no_package_imports_another_packages_private_names(top):
    assert private_imports(top) == []


def test_the_check_sees_a_private_import_across_packages(tmp_path, monkeypatch):
    """The check itself: NH-ORCA's former import of lvca.orca's helpers is found, a sibling's is not."""
    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    for init in (tmp_path / "pkg" / "__init__.py", tmp_path / "pkg" / "sub" / "__init__.py"):
        init.write_text("", encoding="utf-8")
    (tmp_path / "pkg" / "sub" / "vectors.py").write_text("def _det(a, b):\n    return 0\n", encoding="utf-8")
    (tmp_path / "pkg" / "sub" / "lp.py").write_text("from .vectors import _det\n", encoding="utf-8")
    (tmp_path / "pkg" / "nhorca.py").write_text("from .sub import _det, lp\nfrom .sub.vectors import _det\n",
                                                encoding="utf-8")
    monkeypatch.setitem(globals(), "ROOT", tmp_path)
    assert private_imports("pkg") == ["pkg/nhorca.py:1: pkg.sub._det", "pkg/nhorca.py:2: pkg.sub.vectors._det"]
