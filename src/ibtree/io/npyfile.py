"""Bounded ``.npy`` reading, from a file or from a member of an ``.npz`` archive.

The header is parsed first; its dtype must be of an allowed kind, its cells within the budget
and its data within the file (or the archive member) before anything is allocated. A
compressed member is inflated twice: once in pieces to check its checksum, its length and
(through ``validate``) its values, then into the array; so a corrupt or invalid member is
refused holding one piece, never the whole inflated array.
"""

from __future__ import annotations

import math
import os
import struct
import tokenize
import warnings
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .limits import check_cells, check_claim
from .mapdata import first_line
from .values import NUMERIC_KINDS, check_dtype

__all__ = ["NpyHeader", "ZIP_ERRORS", "read_npy_header", "read_npy_array", "NpzArchive"]

#: What numpy's header parser raises on malformed headers.
_HEADER_ERRORS = (ValueError, SyntaxError, TypeError, KeyError, tokenize.TokenError, RecursionError, OverflowError)

#: What :mod:`zipfile` and zlib raise on malformed archives.
ZIP_ERRORS = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    OSError,
    EOFError,
    ValueError,
    struct.error,
    NotImplementedError,
    RuntimeError,
    KeyError,
    OverflowError,
    IndexError,
    TypeError,
    zlib.error,
)

#: Longest .npy header read (numpy's own limit).
_HEADER_BYTES = 10000
#: Longest side an array may claim (any longer is refused, whatever the other sides).
MAX_SIDE = 2**31
#: Bytes inflated per piece when checking a compressed member.
_PIECE = 1 << 20


@dataclass(frozen=True)
class NpyHeader:
    """A parsed ``.npy`` header: ``shape``, ``dtype``, ``fortran_order`` and ``offset``
    (bytes from the start of the stream to the data)."""

    shape: tuple[int, ...]
    dtype: np.dtype
    fortran_order: bool
    offset: int

    @property
    def count(self) -> int:
        """Number of values (the product of the shape)."""
        return math.prod(self.shape)

    @property
    def nbytes(self) -> int:
        """Bytes of data the header claims."""
        return self.count * self.dtype.itemsize


def read_npy_header(handle, path, name: str, *, kinds: str = NUMERIC_KINDS) -> NpyHeader:
    """Parse the header at the start of ``handle`` (a binary stream); refuse a dtype whose
    kind is not in ``kinds`` (see :func:`~ibtree.io.values.check_dtype`)."""
    try:
        version = np.lib.format.read_magic(handle)
        # numpy reads the header's claimed length before checking it: check it first.
        start = handle.tell()
        width = 2 if version == (1, 0) else 4
        claimed = int.from_bytes(handle.read(width), "little")
        if claimed > _HEADER_BYTES:
            raise ValueError(f"header of {claimed} bytes (at most {_HEADER_BYTES})")
        handle.seek(start)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's note on headers written by Python 2
            if version == (1, 0):
                shape, fortran_order, dtype = np.lib.format.read_array_header_1_0(handle)
            elif version in ((2, 0), (3, 0)):
                shape, fortran_order, dtype = np.lib.format.read_array_header_2_0(handle)
            else:
                raise ValueError(f"unsupported .npy version {version[0]}.{version[1]}")
    except InputError:
        raise
    except _HEADER_ERRORS as error:
        raise InputError(f"{path}: {name} is not a valid .npy array ({first_line(error)})") from None
    if kinds == NUMERIC_KINDS:
        check_dtype(dtype, path, name)
    elif dtype.kind not in kinds or dtype.hasobject or dtype.subdtype is not None:
        raise InputError(f"{path}: {name} has dtype {dtype}, expected kind {kinds!r}")
    if dtype.itemsize == 0:
        raise InputError(f"{path}: {name} has dtype {dtype} of zero size")
    if not all(0 <= side <= MAX_SIDE for side in shape):
        raise InputError(f"{path}: {name} has shape {tuple(shape)}; sides are 0 to {MAX_SIDE}")
    return NpyHeader(tuple(int(s) for s in shape), dtype, bool(fortran_order), int(handle.tell()))


def read_npy_array(path, *, max_cells: int, name: str = "array", validate=None) -> np.ndarray:
    """Read a ``.npy`` file in its own dtype, bounded by the file and the cell budget.

    ``validate(values, offset)``, if given, is called on the flat values (C order) before the
    array is returned. Raises :class:`~ibtree.errors.InputError`.
    """
    path = Path(path)
    size = os.path.getsize(path)
    with open(path, "rb") as handle:
        header = read_npy_header(handle, path, name)
        check_cells(path, header.shape, max_cells, what=name)
        check_claim(path, header.offset + header.nbytes, size, f"header and {name} data")
        values = np.fromfile(handle, dtype=header.dtype, count=header.count)
    if values.size != header.count:
        raise InputError(f"{path}: {name} data ends after {values.size} of {header.count} values")
    array = values.reshape(header.shape, order="F" if header.fortran_order else "C")
    if validate is not None:
        validate(array, 0)
    return array


class NpzArchive:
    """An ``.npz`` archive opened for bounded reads of its members (use as a context manager).

    Parameters
    ----------
    path : Path
    """

    def __init__(self, path) -> None:
        self.path = Path(path)
        self._size = os.path.getsize(self.path)
        try:
            self._zip = zipfile.ZipFile(self.path)
            infos = self._zip.infolist()
        except ZIP_ERRORS as error:
            raise InputError(f"{self.path}: cannot read .npz archive ({first_line(error)})") from None
        self._members = {}
        for info in infos:
            key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            self._members[key] = info

    def __enter__(self) -> NpzArchive:
        return self

    def __exit__(self, *exc) -> None:
        self._zip.close()

    @property
    def names(self) -> list[str]:
        """Member names without ``.npy``, sorted."""
        return sorted(self._members)

    def __contains__(self, name: str) -> bool:
        return name in self._members

    def header(self, name: str, *, kinds: str = NUMERIC_KINDS) -> NpyHeader:
        """The member's header (nothing else is read)."""
        info = self._info(name)
        try:
            with self._open(info, name) as stream:
                return read_npy_header(stream, self.path, name, kinds=kinds)
        except InputError:
            raise
        except ZIP_ERRORS as error:
            raise InputError(f"{self.path}: member {name!r} is corrupt ({first_line(error)})") from None

    def read(
        self, name: str, *, max_values: int, kinds: str = NUMERIC_KINDS, validate=None, row: int = 1
    ) -> np.ndarray:
        """Read member ``name`` in its own dtype.

        Parameters
        ----------
        max_values : int
            Budget on its number of values, checked before reading them.
        kinds : str
            Allowed dtype kinds.
        validate : callable, optional
            ``validate(values, offset)`` on flat pieces (C order; the whole array if Fortran
            ordered), each a whole number of ``row`` values, before the array is built.
        """
        path = self.path
        info = self._info(name)
        header = self.header(name, kinds=kinds)
        check_cells(path, header.count, max_values, what=f"member {name!r}")
        if info.file_size != header.offset + header.nbytes:
            raise InputError(
                f"{path}: member {name!r} holds {info.file_size} bytes, its header says {header.offset + header.nbytes}"
            )
        if info.compress_type == zipfile.ZIP_STORED:
            check_claim(path, info.compress_size, self._size, f"member {name!r}")
        else:
            self._check_pieces(info, name, header, None if header.fortran_order else validate, row)
            if not header.fortran_order:
                validate = None
        buffer = np.empty(header.count, dtype=header.dtype)
        with self._open(info, name) as stream:
            try:
                stream.seek(header.offset) if stream.seekable() else stream.read(header.offset)
                view = memoryview(buffer.view(np.uint8))
                done = 0
                while done < header.nbytes:
                    got = stream.readinto(view[done : done + _PIECE])
                    if not got:
                        break
                    done += got
            except InputError:
                raise
            except ZIP_ERRORS as error:
                raise InputError(f"{path}: member {name!r} is corrupt ({first_line(error)})") from None
        if done < header.nbytes:
            raise InputError(f"{path}: member {name!r} ends after {done} of {header.nbytes} bytes")
        array = buffer.reshape(header.shape, order="F" if header.fortran_order else "C")
        if validate is not None:
            validate(array, 0)
        return array

    def _info(self, name: str):
        info = self._members.get(name)
        if info is None:
            raise InputError(f"{self.path}: the archive has no member {name!r}")
        if info.flag_bits & 0x1:
            raise InputError(f"{self.path}: member {name!r} is encrypted")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise InputError(
                f"{self.path}: member {name!r} uses compression method {info.compress_type} (not stored or deflated)"
            )
        return info

    def _open(self, info, name: str):
        try:
            return self._zip.open(info)
        except ZIP_ERRORS as error:
            raise InputError(f"{self.path}: member {name!r} is corrupt ({first_line(error)})") from None

    def _check_pieces(self, info, name: str, header: NpyHeader, validate, row: int) -> None:
        """Inflate the member piece by piece (checksum and length), validating the values."""
        path = self.path
        step = header.dtype.itemsize * max(row, 1)
        piece = max(step, _PIECE // step * step)
        try:
            with self._open(info, name) as stream:
                stream.read(header.offset)
                done = 0
                while done < header.nbytes:
                    data = stream.read(min(piece, header.nbytes - done))
                    if not data:
                        break
                    if validate is not None:
                        usable = len(data) // step * step  # short only at the end
                        validate(np.frombuffer(data[:usable], dtype=header.dtype), done // header.dtype.itemsize)
                    done += len(data)
                if stream.read(1):
                    raise InputError(f"{path}: member {name!r} holds more than its header says")
        except InputError:
            raise
        except ZIP_ERRORS as error:
            raise InputError(f"{path}: member {name!r} is corrupt ({first_line(error)})") from None
        if done < header.nbytes:
            raise InputError(f"{path}: member {name!r} ends after {done} of {header.nbytes} bytes")
