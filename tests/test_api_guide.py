"""docs/api.md's code runs as written: each ```python block of the guide, from a folder that
holds the repository's scenarios/, and what the blocks print is what their comments say."""
from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
GUIDE = ROOT / "docs" / "api.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```", GUIDE.read_text(encoding="utf-8"), flags=re.M | re.S)


def _run(code: str) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(GUIDE), "exec"), {"__name__": "__guide__"})
    return out.getvalue()


@pytest.fixture
def where(tmp_path, monkeypatch):
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_guide_has_its_blocks():
    assert len(BLOCKS) == 8, [b.splitlines()[0] for b in BLOCKS]


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_each_block_of_the_guide_runs_and_prints_what_it_says(index, where):
    code = BLOCKS[index]
    printed = _run(code)
    if "result.status, result.completed" in code:
        assert printed.splitlines()[0] == "completed True"
    if "except oc.ScenarioError" in code:
        keys = [line.split(" ", 1)[0] for line in printed.splitlines()]
        assert keys == ["h", "robots[1].v_max"], printed
    if "head_on_thin" in code:
        rows, separation = printed.split()
        assert rows == "201" and 0.0 < float(separation) < 6.0  # m: they start 6 m apart
        assert (where / "runs" / "head_on_thin" / "summary.json").is_file()
    if "for tau in" in code:
        taus = [float(line.split()[0]) for line in printed.splitlines()]
        assert taus == [1.0, 2.0, 5.0]
    if "scenario_to_toml" in code:
        assert (where / "runs" / "head_on_copy.toml").is_file()
