"""Deterministic mutations of valid files: bytes, headers, truncation, numbers at the limits.

One :class:`Mutator` per target, seeded: the same seed gives the same inputs on every machine
(``make test`` replays a fixed set; ``make fuzz`` draws more, or lets Atheris choose).
"""

from __future__ import annotations

import random
import re

__all__ = ["LIMIT_NUMBERS", "LIMIT_INTEGERS", "Mutator"]

#: Numbers at the limits, as text: zero, signs, powers of two around the integer widths,
#: huge, tiny, non-finite and malformed.
LIMIT_NUMBERS = (
    b"0",
    b"-0",
    b"-1",
    b"1",
    b"2",
    b"255",
    b"256",
    b"65535",
    b"65536",
    b"2147483647",
    b"2147483648",
    b"4294967295",
    b"4294967296",
    b"9223372036854775807",
    b"9223372036854775808",
    b"18446744073709551616",
    b"-2147483649",
    b"-9223372036854775809",
    b"1" + b"0" * 40,
    b"9" * 5000,
    b"1e308",
    b"1e309",
    b"-1e309",
    b"5e-324",
    b"1e-400",
    b"nan",
    b"NaN",
    b"inf",
    b"-inf",
    b"Infinity",
    b".nan",
    b".inf",
    b"0x10",
    b"1_000",
    b"1.5",
    b"-0.0",
    b"",
    b"  ",
    b"1e",
    b"--1",
    b"100000",
    b"200000",
    b"20000",
)

#: Integers at the limits for binary fields (written little and big endian, 1 to 8 bytes).
LIMIT_INTEGERS = (
    0,
    1,
    2,
    0x7F,
    0x80,
    0xFF,
    0x100,
    0x7FFF,
    0x8000,
    0xFFFF,
    0x10000,
    0x7FFFFFFF,
    0x80000000,
    0xFFFFFFFF,
    2**63 - 1,
    2**64 - 1,
    100000,
    200000,
)

_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


class Mutator:
    """Mutations of a list of seed inputs.

    Parameters
    ----------
    seeds : list of bytes
        Valid inputs of one format.
    seed : int
        Random seed.
    header : int
        Bytes counted as the header: a third of the byte mutations land there.
    """

    def __init__(self, seeds, seed: int, *, header: int = 128) -> None:
        if not seeds:
            raise ValueError("no seed inputs")
        self.seeds = [bytes(s) for s in seeds]
        self.random = random.Random(seed)
        self.header = header

    def __iter__(self):
        return self

    def __next__(self) -> bytes:
        data = bytearray(self.random.choice(self.seeds))
        for _ in range(self.random.choice((1, 1, 1, 2, 3, 8))):
            data = self._mutate(data)
        return bytes(data)

    def _position(self, data) -> int:
        if not data:
            return 0
        if self.random.random() < 0.33:
            return self.random.randrange(min(len(data), self.header))
        return self.random.randrange(len(data))

    def _mutate(self, data: bytearray) -> bytearray:
        rng = self.random
        kind = rng.randrange(11)
        if not data:
            return bytearray(rng.randbytes(rng.randrange(1, 16)))
        at = self._position(data)
        if kind == 0:  # flip a bit
            data[at] ^= 1 << rng.randrange(8)
        elif kind == 1:  # a random byte
            data[at] = rng.randrange(256)
        elif kind == 2:  # insert random bytes
            data[at:at] = rng.randbytes(rng.choice((1, 2, 4, 16, 100)))
        elif kind == 3:  # delete a range
            del data[at : at + rng.choice((1, 2, 4, 16, 100, len(data)))]
        elif kind == 4:  # truncate
            del data[rng.randrange(len(data)) :]
        elif kind == 5:  # duplicate a range
            span = rng.choice((1, 4, 16, 256))
            data[at:at] = data[at : at + span]
        elif kind == 6 or kind == 7:  # a number in the text at the limits
            numbers = list(_NUMBER.finditer(bytes(data[: 1 << 16])))
            if numbers:
                match = rng.choice(numbers)
                data[match.start() : match.end()] = rng.choice(LIMIT_NUMBERS)
            else:
                data[at:at] = rng.choice(LIMIT_NUMBERS)
        elif kind == 8:  # a binary integer field at the limits
            width = rng.choice((1, 2, 4, 8))
            value = rng.choice(LIMIT_INTEGERS) & ((1 << (8 * width)) - 1)
            data[at : at + width] = value.to_bytes(width, rng.choice(("little", "big")))
        elif kind == 9:  # splice with another seed
            other = rng.choice(self.seeds)
            cut = rng.randrange(len(other) + 1)
            data = data[:at] + bytearray(other[cut:])
        else:  # replace a range by one byte value (runs of zeros, 0xFF, newlines)
            span = rng.choice((1, 8, 64, 1024))
            data[at : at + span] = bytes([rng.choice((0, 0xFF, 10, 32, 0x30))]) * span
        return data
