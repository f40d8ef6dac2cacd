"""JSON that Eva writes (reports, --json files): strict, so every parser reads it."""

from __future__ import annotations

import json
import math
from pathlib import Path


def strict_json(value: object, **kwargs) -> str:
    """`value` as JSON with a figure that is not a finite number (the mean of nothing) as
    null, never NaN or Infinity, which json.dumps would write and no other parser reads."""
    return json.dumps(_finite(value), allow_nan=False, **kwargs)


def _finite(value: object) -> object:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def emit(result: dict, path: str | None) -> None:
    """Print `result`, and write it to `path` if one is given."""
    text = strict_json(result, indent=2)
    if path:
        Path(path).write_text(text + "\n")
    print(text)
