"""The questionnaires of a study: :mod:`orchestrator.questionnaire`'s names (the module lives below
``orchestrator.study`` and ``orchestrator.live``, which both use it)."""
from __future__ import annotations

from ..questionnaire import (ITEM_SCALE, TLX_KEYS, TLX_MODES, TLX_PAIRS, TLX_SCALES, TLX_STEP, AnswerError,
                             check_answer, definition, item_scale, tlx_score, tlx_weights)

__all__ = ["ITEM_SCALE", "TLX_KEYS", "TLX_MODES", "TLX_PAIRS", "TLX_SCALES", "TLX_STEP", "AnswerError",
           "check_answer", "definition", "item_scale", "tlx_score", "tlx_weights"]
