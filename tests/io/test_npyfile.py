"""Bounded ``.npy`` reading from files and ``.npz`` members: zip bombs refused by their header,
truncated members, object arrays never unpickled (``ibtree/io/npyfile.py``)."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest

from handmade import npy_header
from ibtree import InputError
from ibtree.io import read_map


def test_an_npz_bomb_is_refused_by_its_header_before_inflating(tmp_path):
    header = npy_header("|u1", (32768, 32768, 2))
    buffer = io.BytesIO()
    with (
        zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive,
        archive.open("p_y_given_x.npy", "w", force_zip64=True) as member,
    ):
        member.write(header)
        member.write(bytes(1 << 22))  # the rest would be zeros too; the header already claims 2**31
    (tmp_path / "bomb.npz").write_bytes(buffer.getvalue())
    with pytest.raises(InputError, match="cell budget"):
        read_map(tmp_path / "bomb.npz")


def test_a_truncated_compressed_member_is_refused_holding_one_piece(tmp_path):
    conditional = np.full((600, 600, 2), 0.5)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, p_y_given_x=conditional)
    data = bytearray(buffer.getvalue())
    # Flip a byte in the middle of the deflated stream: the checksum (or inflate) fails.
    data[len(data) // 2] ^= 0x55
    (tmp_path / "bad.npz").write_bytes(bytes(data))
    with pytest.raises(InputError, match="p_y_given_x"):
        read_map(tmp_path / "bad.npz")


def test_object_arrays_are_refused_without_unpickling(tmp_path):
    np.save(tmp_path / "m.npy", np.array([None, 1.0], dtype=object), allow_pickle=True)
    with pytest.raises(InputError, match="Python objects"):
        read_map(tmp_path / "m.npy")
