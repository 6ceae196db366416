"""Reading pickled ``.npy`` dictionaries without running what a file smuggles in.

Some datasets (ViTRA) ship each episode as ``np.save`` of a Python dict: an object-dtype
``.npy`` whose payload is a pickle stream. Plain ``np.load`` with pickles allowed would
import and call whatever the stream names. :class:`RestrictedUnpickler` admits only the
callables numpy needs to rebuild arrays, dtypes and scalars; plain containers and scalars
(dict, list, tuple, str, int, float, bool, None) need no callable at all. Anything else —
``os.system``, ``builtins.eval``, a class of some package — is refused with
:class:`~ego2robot.errors.InputError` before it is resolved.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from ego2robot.errors import InputError

_ALLOWED: frozenset[tuple[str, str]] = frozenset(
    (module, name)
    for module in ("numpy.core.multiarray", "numpy._core.multiarray")
    for name in ("_reconstruct", "scalar")
) | frozenset(
    {
        ("numpy", "ndarray"),
        ("numpy", "dtype"),
        ("numpy.core.numeric", "_frombuffer"),
        ("numpy._core.numeric", "_frombuffer"),
        ("builtins", "set"),
        ("builtins", "frozenset"),
        ("builtins", "complex"),
        ("collections", "OrderedDict"),
    }
)


class RestrictedUnpickler(pickle.Unpickler):
    """An unpickler that resolves only numpy's array/dtype/scalar constructors."""

    def __init__(self, file, path: str | Path = "<stream>") -> None:
        super().__init__(file)
        self._path = path

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _ALLOWED:
            return super().find_class(module, name)
        raise InputError(
            self._path, f"refused to unpickle '{module}.{name}' (only numpy arrays and plain containers are allowed)"
        )


def load_pickled_npy(path: str | Path, max_bytes: int = 2 << 30) -> Any:
    """Load a ``.npy`` file; object arrays are unpickled with :class:`RestrictedUnpickler`.

    Returns the array, or the single object of a 0-d object array (``np.save(dict)``).
    Files larger than ``max_bytes`` are refused before reading.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    if path.stat().st_size > max_bytes:
        raise InputError(path, f"is {path.stat().st_size} bytes, over the {max_bytes}-byte limit")
    with open(path, "rb") as handle:
        try:
            version = np.lib.format.read_magic(handle)
            read_header = {(1, 0): np.lib.format.read_array_header_1_0}.get(
                version, np.lib.format.read_array_header_2_0
            )
            shape, _fortran, dtype = read_header(handle)
        except ValueError as exc:
            raise InputError(path, f"not a .npy file ({exc})") from exc
        if not dtype.hasobject:
            count = int(np.prod(shape))
            if count * dtype.itemsize > max_bytes:
                raise InputError(path, f"array of shape {shape} is over the {max_bytes}-byte limit")
            handle.seek(0)
            return np.lib.format.read_array(handle, allow_pickle=False)
        try:
            value = RestrictedUnpickler(io.BufferedReader(handle), path).load()
        except InputError:
            raise
        except (pickle.UnpicklingError, EOFError, AttributeError, TypeError, ValueError) as exc:
            raise InputError(path, f"corrupt pickled payload ({exc.__class__.__name__}: {exc})") from exc
    if isinstance(value, np.ndarray) and value.dtype.hasobject and value.shape == ():
        return value.item()
    return value
