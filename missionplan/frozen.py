"""Read-only containers for the fields of frozen dataclasses.

A frozen dataclass only stops assignment to its fields; a dict or a writable
array in a field can still be changed in place, and a dict makes ``hash()``
fail.  The hand-off types of the pipeline therefore hold tuples,
:class:`FrozenMap` instead of dicts, and arrays made read-only by
:func:`readonly_array`.

Hashing: value objects (a Scenario and its parts, a Mission and its parts) are
equal and hash alike when their contents are; result objects that hold large
arrays (Layout, RoutingResult, VehicleRoute, Plan, ...) are declared
``eq=False`` and compare and hash by identity.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any, TypeVar

import numpy as np

K = TypeVar("K")
V = TypeVar("V")


class FrozenMap(Mapping[K, V]):
    """A read-only mapping that keeps its insertion order and hashes by its items (values must be hashable).

    It equals any mapping with the same items, a plain dict included.
    """

    __slots__ = ("_data",)

    def __init__(self, items: Mapping[K, V] | Any = ()):
        object.__setattr__(self, "_data", dict(items))

    def __getitem__(self, key: K) -> V:
        return self._data[key]

    def __iter__(self) -> Iterator[K]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(frozenset(self._data.items()))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"a {type(self).__name__} cannot be changed")

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._data!r})"

    def __reduce__(self):
        return (type(self), (self._data,))


def freeze_mapping(value: Mapping) -> FrozenMap:
    """A FrozenMap of ``value`` with nested dicts, lists and arrays frozen too."""
    return FrozenMap({k: _freeze(v) for k, v in value.items()})


def _freeze(value: Any) -> Any:
    if isinstance(value, Mapping):
        return freeze_mapping(value)
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, np.ndarray):
        return readonly_array(value)
    return value


def readonly_array(value: Any, dtype: Any = None) -> np.ndarray:
    """``value`` as an array that cannot be written to (a copy unless it already is one)."""
    arr = np.asarray(value, dtype=dtype)
    if arr.flags.writeable:
        arr = arr.copy()
        arr.setflags(write=False)
    return arr
