"""JSON ``default=`` hook shared by the writers: numpy arrays/scalars, paths, mappings."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["json_default", "json_default_lenient", "json_default_with_mappings"]


def _convert(obj: Any, *, mappings: bool, lenient: bool) -> Any:
    import numpy as np  # here, not at module level: the CLI imports this at start-up

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if mappings and isinstance(obj, Mapping):
        return dict(obj)
    if isinstance(obj, Path) or lenient:
        return str(obj)
    msg = f"not JSON serialisable: {type(obj).__name__}"
    raise TypeError(msg)


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)``: arrays to lists, numpy scalars to Python, Path to str.

    Anything else raises TypeError (``not JSON serialisable: <type>``).
    """
    return _convert(obj, mappings=False, lenient=False)


def json_default_with_mappings(obj: Any) -> Any:
    """As :func:`json_default`, and any Mapping (e.g. a read-only view) to a dict."""
    return _convert(obj, mappings=True, lenient=False)


def json_default_lenient(obj: Any) -> Any:
    """As :func:`json_default_with_mappings`, but anything else becomes ``str(obj)``."""
    return _convert(obj, mappings=True, lenient=True)
