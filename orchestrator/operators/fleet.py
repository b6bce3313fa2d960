"""Every human-operator model of a run stepped in C (the extension ``orchestrator._operators``)."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from orchestrator.errors import SourceError

from .human import HumanOperator


def human_fleet(operators: Sequence[HumanOperator], rows: Sequence[int], data: np.ndarray,
                columns: tuple[int, int, int, int, int, int]):
    """The human-operator models ``operators`` stepped together in C, or None.

    The C model (``csrc/operators.c``, the extension ``orchestrator._operators``
    built at install) is :class:`HumanOperator`'s step bit for bit: the same
    operations in the same order, the same math functions, the same noise
    generators. It starts from each model's state (reset, or stepped in
    Python), so the two can alternate; ``fleet.sync()`` writes its state back
    into the objects.

    Parameters
    ----------
    operators : sequence of HumanOperator
        Models after :meth:`HumanOperator.reset`, each at most once.
    rows : sequence of int
        The bus row of each model.
    data : numpy.ndarray
        The bus (C-contiguous float64, rows by signals); the fleet keeps a
        pointer into it.
    columns : (int, int, int, int, int, int)
        Bus columns of x, y, theta, force (read) and v_ref, omega_ref (written).

    Returns
    -------
    orchestrator._operators.Fleet or None
        ``fleet.step(k)`` steps every model at step k and returns -1, or the
        index of the first model whose commands are not finite. None when the
        extension was not built (the caller steps the models in Python), or
        with ``LVCA_OPERATORS_C=0``.
    """
    for op in operators:
        if not op.steps_in_c:
            raise ValueError("the C model has neither the local rendering loop nor the hands-off handle "
                             "(k_h = 0): step such a model in Python (HumanOperator.step)")
    # read on the package, where the extension is re-exported: setting
    # orchestrator.operators._operators = None there switches the C models off
    from . import _operators as compiled

    if compiled is None:
        return None
    for op in operators:
        if op._h is None:
            raise SourceError("HumanOperator.step called before reset(h)")
    if len({id(op) for op in operators}) != len(operators):
        raise ValueError("each human-operator model can be in a fleet once")
    return compiled.Fleet(list(operators), list(rows), data, tuple(columns), SourceError)


def load_compiled():
    """The C extension ``orchestrator._operators`` (the human-operator models and the bus loops
    of a step), or None when it was not built (no compiler at install) or ``LVCA_OPERATORS_C=0``:
    then the same steps run in Python and numpy with the same results."""
    import os

    if os.environ.get("LVCA_OPERATORS_C", "1") == "0":
        return None
    try:
        from .. import _operators as module
    except ImportError:  # no compiler at install: HumanOperator steps each robot in Python
        return None
    return module


_operators = load_compiled()
