"""Pin the OpenBLAS thread count while a task runs.

A multi-threaded BLAS sums in an order that depends on its thread count, so the
same trial gives results that differ in the last bits between ``--jobs 1`` (the
default thread count), local workers and Dask workers (which start with
``OPENBLAS_NUM_THREADS=1``).  Every task therefore runs with one BLAS thread,
wherever it runs: results are bit-identical across execution modes, and N
worker processes do not oversubscribe the cores.  (threadpoolctl does this in
general; it is not a dependency, and phri only meets the OpenBLAS builds that
numpy and scipy ship.)
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Callable, Iterator

__all__ = ["single_threaded_blas"]

# (setter, getter) symbol names of the OpenBLAS builds bundled with numpy and scipy
_SYMBOLS = (
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
    ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
    ("openblas_set_num_threads", "openblas_get_num_threads"),
)

_Pair = tuple[Callable[[int], None], Callable[[], int]]
_found: dict[str, list[_Pair]] = {}


def _loaded_openblas() -> list[str]:
    try:
        with open(f"/proc/{os.getpid()}/maps", encoding="utf-8", errors="replace") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line.lower()}
    except OSError:  # not Linux: leave the thread count alone
        return []
    return sorted(p for p in paths if p.startswith("/") and ".so" in os.path.basename(p))


def _controls() -> list[_Pair]:
    out: list[_Pair] = []
    for path in _loaded_openblas():
        if path not in _found:
            pairs: list[_Pair] = []
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                _found[path] = pairs
                continue
            for set_name, get_name in _SYMBOLS:
                setter = getattr(lib, set_name, None)
                getter = getattr(lib, get_name, None)
                if setter is not None and getter is not None:
                    setter.argtypes = [ctypes.c_int]
                    setter.restype = None
                    getter.argtypes = []
                    getter.restype = ctypes.c_int
                    pairs.append((setter, getter))
                    break
            _found[path] = pairs
        out.extend(_found[path])
    return out


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Run the body with one OpenBLAS thread in every loaded OpenBLAS; restore afterwards."""
    if not sys.platform.startswith("linux"):
        yield
        return
    # Load the BLAS builds the tasks use now, so that a first import inside the
    # task cannot bring in a library this function has not pinned.
    with contextlib.suppress(ImportError):
        import numpy.linalg  # noqa: F401
        import scipy.linalg  # noqa: F401
    controls = _controls()
    previous = [get() for _, get in controls]
    for set_, _ in controls:
        set_(1)
    try:
        yield
    finally:
        for (set_, _), n in zip(controls, previous, strict=True):
            set_(n)
