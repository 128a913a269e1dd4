"""Deferred dataclass fields: computed once on first read, frozen otherwise."""

from __future__ import annotations

import dataclasses

import pytest

from ibtree.core.deferred import Deferred, deferred_field, stored


@dataclasses.dataclass(frozen=True, eq=False)
class _Box:
    side: float
    area: float = deferred_field()
    label: object = deferred_field(None)


def test_a_deferred_value_is_computed_once_on_first_read_and_kept():
    calls = []

    def area(box):
        calls.append(box)
        return box.side * box.side

    box = _Box(3.0, Deferred(area))
    assert calls == [] and isinstance(stored(box, "area"), Deferred)
    assert box.area == 9.0 and box.area == 9.0
    assert calls == [box] and stored(box, "area") == 9.0
    assert box.label is None  # the default


def test_plain_values_pass_through_and_the_instance_stays_frozen():
    box = _Box(2.0, 5.0, "x")
    assert (box.area, box.label) == (5.0, "x")
    with pytest.raises(dataclasses.FrozenInstanceError):
        box.area = 1.0
    with pytest.raises(TypeError):
        _Box(2.0)  # a deferred field without a default is required
    # replace() reads the field: the copy holds the computed value.
    copy = dataclasses.replace(_Box(4.0, Deferred(lambda b: b.side + 1)), side=1.0)
    assert copy.area == 5.0


def test_two_threads_reading_a_pending_value_get_one_object_computed_once():
    import threading

    started = threading.Event()
    release = threading.Event()
    calls = []

    def slow(box):
        calls.append(box)
        started.set()
        release.wait(5.0)  # the second reader arrives while this one computes
        return [box.side]

    box = _Box(2.0, Deferred(slow))
    seen = []
    first = threading.Thread(target=lambda: seen.append(box.area))
    first.start()
    started.wait(5.0)
    second = threading.Thread(target=lambda: seen.append(box.area))
    second.start()
    release.set()
    first.join(5.0)
    second.join(5.0)
    assert len(calls) == 1 and len(seen) == 2 and seen[0] is seen[1] == [2.0]


def test_a_declared_shape_is_read_without_computing_and_pickling_keeps_it():
    import pickle

    import numpy as np

    from ibtree.core.deferred import shape_of

    box = _Box(3.0, Deferred(np.zeros, (4, 2)))
    assert shape_of(box, "area") == (4, 2) and isinstance(stored(box, "area"), Deferred)
    copy = pickle.loads(pickle.dumps(stored(box, "area")))
    assert (copy.compute, copy.shape) == (np.zeros, (4, 2)) and copy.lock is not stored(box, "area").lock
    assert shape_of(_Box(1.0, Deferred(abs)), "area") is None  # nothing declared
    assert shape_of(_Box(1.0, np.ones(3)), "area") == (3,)
