"""Fields of frozen dataclasses that are computed on first read.

Some results are large and rarely needed: the class-major ``p(y|x)`` of a problem built from
occupancy (``(1 - p, p)``, twice the size of the occupancy itself), or the display values of
an abstraction (a pass over every cell). A :class:`deferred_field` holds either the value or
a :class:`Deferred` that computes it from the instance the first time the field is read;
from then on the value is kept. To the reader nothing changes: the field is an ordinary
attribute, the value the same.

Reading is thread-safe: a pending value is computed under its own lock, so two threads that
read it at once get the same object, computed once (a chunked solve reads results from
several threads). A :class:`Deferred` may declare the shape of its value, so that a reader of
the shape alone (:func:`shape_of`) computes nothing.

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Square:
...     side: float
...     area: float = deferred_field()
>>> square = Square(3.0, Deferred(lambda s: s.side ** 2))
>>> square.area
9.0
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["Deferred", "deferred_field", "shape_of", "stored"]


class Deferred:
    """A value still to compute: ``compute(instance)`` gives it.

    Parameters
    ----------
    compute : callable
        Called once, with the dataclass instance, on the first read of the field.
    shape : tuple of int, optional
        The shape of the value it computes, when known beforehand (see :func:`shape_of`).
    """

    __slots__ = ("compute", "lock", "shape")

    def __init__(self, compute: Callable[[Any], Any], shape: tuple[int, ...] | None = None) -> None:
        self.compute = compute
        self.shape = None if shape is None else tuple(int(s) for s in shape)
        # Held while computing: a second reader waits for the value instead of computing it.
        self.lock = threading.Lock()

    def __reduce__(self):
        # Pickled and copied without its lock (a new one is made).
        return (Deferred, (self.compute, self.shape))

    def __repr__(self) -> str:
        return f"Deferred({self.compute!r})"


class deferred_field:  # noqa: N801 - used like dataclasses.field
    """A data descriptor for a dataclass field whose value may be a :class:`Deferred`.

    Used as the field's default (``name: T = deferred_field()``, or
    ``deferred_field(None)`` for a field with default ``None``): dataclasses pass the value
    given to ``__init__`` to :meth:`__set__`, and every read goes through :meth:`__get__`,
    which computes a :class:`Deferred` value once and keeps the result. Frozen dataclasses
    stay frozen: assignment outside ``__init__`` still raises ``FrozenInstanceError``.

    Parameters
    ----------
    default : optional
        The field's default; omitted, the field is required.
    """

    def __init__(self, default: Any = dataclasses.MISSING) -> None:
        self.default = default

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = f"_deferred_{name}"

    def __get__(self, instance, owner=None):
        if instance is None:
            # What dataclasses read as the field's default (MISSING: no default).
            return self.default
        value = instance.__dict__[self.slot]
        if isinstance(value, Deferred):
            with value.lock:
                # Another thread may have computed it while this one waited.
                value = instance.__dict__[self.slot]
                if isinstance(value, Deferred):
                    computed = value.compute(instance)
                    instance.__dict__[self.slot] = computed
                    value = computed
        return value

    def __set__(self, instance, value) -> None:
        instance.__dict__[self.slot] = value


def stored(instance, name: str):
    """The value held by the deferred field ``name`` of ``instance``, without computing it
    (a :class:`Deferred` while it is pending)."""
    return instance.__dict__[f"_deferred_{name}"]


def shape_of(instance, name: str) -> tuple[int, ...] | None:
    """The shape of the deferred field ``name`` of ``instance`` without computing it: the
    value's, or the one its pending :class:`Deferred` declares (None if it declares none).

    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Cells:
    ...     values: object = deferred_field()
    >>> shape_of(Cells(Deferred(lambda c: [0] * 5, shape=(5,))), "values")
    (5,)
    """
    value = stored(instance, name)
    if isinstance(value, Deferred):
        return value.shape
    return tuple(getattr(value, "shape", ()))
