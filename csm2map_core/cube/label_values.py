"""What a parsed ISIS label holds: ordered aggregations (the module, objects, groups)
that may repeat a key, and values with units.

They behave as pvl's (``pvl.collections``: OrderedMultiDict, PVLObject, PVLGroup,
Quantity), so that code written for either reads both: ``label[key]`` is the first
value of ``key``, iteration, ``items()`` and ``keys()`` go over every (key, value) pair
in label order, ``getall(key)`` gives all values of a key. They are our own because
importing pvl costs 0.1-0.2 s (it imports urllib's HTTP client), which every
``isistools`` command paid; pvl is imported only to write labels or to parse what the
fast parser leaves to it (cube/label.py).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, NamedTuple

__all__ = ["Quantity", "Aggregation", "LabelModule", "LabelObject", "LabelGroup",
           "from_pvl"]


class Quantity(NamedTuple):
    """A value with its units, e.g. ``3396190.0 <meters>`` -> (3396190.0, "meters")."""

    value: Any
    units: str

    def __int__(self) -> int:
        return int(self.value)

    def __float__(self) -> float:
        return float(self.value)


class Aggregation(dict):
    """An ordered mapping that may hold a key more than once (pvl's OrderedMultiDict).

    The ``dict`` part maps each key to the list of its values; the pairs themselves
    are kept in order.
    """

    def __init__(self, items: Any = ()) -> None:
        super().__init__()
        self._pairs: list[tuple[str, Any]] = []
        for key, value in items.items() if hasattr(items, "items") else items:
            self.append(key, value)

    def append(self, key: str, value: Any) -> None:
        """Add ``key = value`` at the end (an existing key keeps its other values)."""
        self._pairs.append((key, value))
        values = dict.get(self, key)
        if values is None:
            dict.__setitem__(self, key, [value])
        else:
            values.append(value)

    def getall(self, key: str) -> list[Any]:
        """Every value of ``key``, in order (KeyError when there is none)."""
        return list(dict.__getitem__(self, key))

    def __getitem__(self, key: Any) -> Any:
        if isinstance(key, (int, slice)):
            return self._pairs[key]
        return dict.__getitem__(self, key)[0]

    def __setitem__(self, key: str, value: Any) -> None:
        """Replace every value of ``key`` by ``value`` (at the first one's place)."""
        if key not in self:
            self.append(key, value)
            return
        dict.__setitem__(self, key, [value])
        first = next(i for i, (k, _) in enumerate(self._pairs) if k == key)
        self._pairs = [*self._pairs[:first], (key, value),
                       *(p for p in self._pairs[first + 1:] if p[0] != key)]

    def __delitem__(self, key: str) -> None:
        dict.__delitem__(self, key)
        self._pairs = [p for p in self._pairs if p[0] != key]

    def get(self, key: str, default: Any = None) -> Any:
        return self[key] if key in self else default

    def __iter__(self) -> Iterator[tuple[str, Any]]:
        return iter(self._pairs)

    def __len__(self) -> int:
        return len(self._pairs)

    def keys(self) -> list[str]:  # type: ignore[override]
        return [k for k, _ in self._pairs]

    def values(self) -> list[Any]:  # type: ignore[override]
        return [v for _, v in self._pairs]

    def items(self) -> list[tuple[str, Any]]:  # type: ignore[override]
        return list(self._pairs)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Aggregation) and type(self) is type(other) and (
            self._pairs == other._pairs)

    def __ne__(self, other: object) -> bool:
        return not self == other

    __hash__ = None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._pairs!r})"


class LabelModule(Aggregation):
    """A whole label (pvl's PVLModule)."""


class LabelObject(Aggregation):
    """``Object = NAME ... End_Object`` (pvl's PVLObject)."""


class LabelGroup(Aggregation):
    """``Group = NAME ... End_Group`` (pvl's PVLGroup)."""


def from_pvl(value: Any) -> Any:
    """pvl's parse of a label (or any of its values) as these types."""
    from pvl.collections import PVLGroup, PVLObject
    from pvl.collections import Quantity as PvlQuantity

    if isinstance(value, PvlQuantity):
        return Quantity(from_pvl(value.value), value.units)
    if isinstance(value, dict):
        cls = (LabelObject if isinstance(value, PVLObject)
               else LabelGroup if isinstance(value, PVLGroup) else LabelModule)
        return cls([(k, from_pvl(v)) for k, v in value.items()])
    if isinstance(value, list):
        return [from_pvl(v) for v in value]
    if isinstance(value, frozenset):
        return frozenset(from_pvl(v) for v in value)
    return value
