"""JSON that every reader takes: a non-finite float is ``null``, never ``NaN`` or ``Infinity``.

Python's ``json`` writes ``NaN`` for a float NaN (``allow_nan=True`` by default), which is not JSON: ``jq``, a
browser's ``JSON.parse`` and most other languages' parsers refuse the whole document. A run aborted at step 1 has
no S_t, and its summary said ``"S_t": NaN``.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite(obj: Any) -> Any:
    """``obj`` with every non-finite float as None and numpy values as Python ones, recursively."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if hasattr(obj, 'tolist'):                  # numpy arrays and scalars
        return finite(obj.tolist())
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`finite` ``(obj)``, refusing NaN should one remain (``default`` may be given for other
    types: ``str`` by default)."""
    kwargs.setdefault('default', str)
    return json.dumps(finite(obj), allow_nan=False, **kwargs)
