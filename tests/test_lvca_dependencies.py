"""The LVCA FMU description's dependency lists (models/lvca_fmu.py): the fast joining of
:func:`_dependency_texts` against :func:`_lvca_dependencies`, the readable rule, row by row."""
from __future__ import annotations

import pytest

from models import lvca_fmu as L


@pytest.mark.parametrize("n, circles, segments", [(1, 4, 8), (2, 0, 0), (4, 4, 8), (7, 1, 3), (23, 2, 0)])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fast_dependencies_are_the_rule(n, circles, segments, fmi_version):
    rows = L._lvca_rows(L.lvca_config(n, circles, segments))
    outputs = [r for r in rows if r.meta.causality == "output"]
    assert len(outputs) >= n
    index = {r.vr: r.vr + 1 for r in rows}
    label = (lambda d: str(index[d.vr])) if fmi_version == 2 else (lambda d: str(d.vr))
    for initial in (False, True):
        want = [" ".join(label(d) for d in L._lvca_dependencies(rows, o, initial)) for o in outputs]
        assert L._dependency_texts(rows, outputs, initial, label) == want
