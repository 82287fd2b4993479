"""JSON for other programs: a figure that does not exist is ``null``, never ``NaN``.

Python's ``json`` writes a float NaN or infinity as ``NaN`` / ``Infinity``, which is no JSON:
``jq``, a browser and most parsers refuse the whole document. A metric that is undefined for
a run (the rise time of a K that never rose, the overshoot of a controller without a target)
is ``nan`` in the code; every ``--json`` output and ``metrics.json`` goes through
:func:`dumps`, which writes it as ``null``.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite(obj: Any) -> Any:
    """``obj`` with every non-finite float (numpy's too) replaced by None, in nested dicts,
    lists and tuples; numpy scalars and arrays become plain numbers and lists."""
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):  # numpy scalar or array
        return finite(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """:func:`json.dumps` of :func:`finite` ``(obj)``; raises rather than write a NaN."""
    return json.dumps(finite(obj), allow_nan=False, **kwargs)
