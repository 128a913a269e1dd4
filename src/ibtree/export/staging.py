"""All-or-nothing outputs: every file written beside its target, renamed only when all are.

Every writer of ibtree goes through :class:`StagedOutputs`, which writes each file beside its
target under a temporary name and renames them all only when every one was written: a
failure leaves no partial output.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = [
    "IMAGE_FORMATS",
    "StagedOutputs",
    "committing",
    "discard_open_outputs",
    "forget_partial",
    "track_partial",
]


#: Image formats :meth:`StagedOutputs.write_indexed_image` writes, by lower-case extension:
#: all lossless (WebP in its lossless mode). JPEG is left out on purpose: it blurs leaf
#: borders and shifts colours, including the unknown colour.
IMAGE_FORMATS = {
    ".png": "PNG",
    ".gif": "GIF",
    ".bmp": "BMP",
    ".tif": "TIFF",
    ".tiff": "TIFF",
    ".webp": "WEBP",
}


class StagedOutputs:
    """Write several files all-or-nothing.

    Use as a context manager; :meth:`path_for` gives a temporary path beside each target.
    On a clean exit every temporary file is renamed onto its target; on an exception all of
    them are deleted and no target is touched.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with StagedOutputs() as staged:
    ...     _ = staged.path_for(folder / "a.txt").write_text("hello")
    >>> (folder / "a.txt").read_text()
    'hello'
    """

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def path_for(self, target) -> Path:
        """A fresh temporary path in ``target``'s folder, renamed onto it on success."""
        target = Path(target)
        folder = target.parent if str(target.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"{target}: cannot write: folder {str(folder)!r} does not exist")
        if target.is_dir():
            raise InputError(f"{target}: cannot write: it is a folder")
        resolved = target.resolve()
        if any(other.resolve() == resolved for _temporary, other in self._pending):
            raise InputError(f"{target}: two outputs would be written to the same file")
        temporary = _new_file_beside(folder, target.name)
        self._pending.append((temporary, target))
        return temporary

    def write_json(self, target, document: dict) -> None:
        """Stage a JSON document.

        Serialised with orjson, some 30 times faster than the standard library on documents
        with tens of thousands of leaves; its output is the same JSON (shortest round-trip
        floats). C-contiguous numpy arrays may stand in for lists. The documents of this
        module hold no NaN or inf (see :func:`json_number`).
        """
        import orjson

        options = orjson.OPT_APPEND_NEWLINE | orjson.OPT_SERIALIZE_NUMPY
        self.path_for(target).write_bytes(orjson.dumps(document, option=options))

    def write_indexed_png(self, target, indices: np.ndarray, palette: np.ndarray) -> None:
        """Stage the image ``palette[indices]`` as PNG: a palette PNG when ``indices`` is uint8.

        Parameters
        ----------
        indices : ndarray of uint8 or int, shape (rows, columns)
        palette : ndarray of uint8, shape (n_colours, 3)
            At most 256 colours for a palette PNG; otherwise an RGB PNG is written.
        """
        from PIL import Image

        if indices.dtype != np.uint8 or palette.shape[0] > 256:
            self.write_png(target, palette[indices])
            return
        rows, columns = indices.shape
        image = Image.frombytes("P", (columns, rows), np.ascontiguousarray(indices).tobytes())
        image.putpalette(np.ascontiguousarray(palette, dtype=np.uint8).tobytes())
        image.save(self.path_for(target), format="PNG", compress_level=_PNG_COMPRESSION)

    def write_indexed_image(
        self, target, indices: np.ndarray, palette: np.ndarray, *, image_format: str | None = None
    ) -> None:
        """Stage ``palette[indices]`` in the format of ``target``'s extension (:data:`IMAGE_FORMATS`).

        PNG goes through :meth:`write_indexed_png`. GIF is a palette format only (at most 256
        colours, else :class:`InputError`: it would quantise colours); the others are written
        as RGB (WebP losslessly).
        """
        from PIL import Image, features

        target = Path(target)
        if image_format is None:
            image_format = IMAGE_FORMATS.get(target.suffix.lower())
        if image_format not in IMAGE_FORMATS.values():
            raise InputError(
                f"{target}: cannot write {target.suffix or '(no extension)'!r} images; "
                f"use one of {', '.join(sorted(IMAGE_FORMATS))}"
            )
        if image_format == "PNG":
            self.write_indexed_png(target, indices, palette)
            return
        if image_format == "WEBP" and not features.check("webp"):
            raise InputError(f"{target}: this Pillow was built without WebP; use .png")
        if image_format == "GIF":
            if indices.dtype != np.uint8 or palette.shape[0] > 256:
                raise InputError(
                    f"{target}: GIF holds at most 256 colours; this rendering has {palette.shape[0]} (use .png)"
                )
            rows, columns = indices.shape
            image = Image.frombytes("P", (columns, rows), np.ascontiguousarray(indices).tobytes())
            image.putpalette(np.ascontiguousarray(palette, dtype=np.uint8).tobytes())
            image.save(self.path_for(target), format="GIF")
            return
        options = {"lossless": True} if image_format == "WEBP" else {}
        Image.fromarray(np.ascontiguousarray(palette[indices])).save(
            self.path_for(target), format=image_format, **options
        )

    def write_png(self, target, image: np.ndarray) -> None:
        """Stage an RGB or greyscale uint8 image as PNG."""
        from PIL import Image

        Image.fromarray(image).save(self.path_for(target), format="PNG", compress_level=_PNG_COMPRESSION)

    def __enter__(self) -> StagedOutputs:
        _OPEN.append(self)
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        try:
            if exc_type is None:
                with committing():
                    for temporary, target in self._pending:
                        os.replace(temporary, target)
            else:
                for temporary, _target in self._pending:
                    temporary.unlink(missing_ok=True)
            self._pending.clear()
        finally:
            if self in _OPEN:
                _OPEN.remove(self)


#: Every :class:`StagedOutputs` inside its ``with`` block, and the other partial outputs
#: being written (see :func:`track_partial`), for :func:`discard_open_outputs`.
_OPEN: list[StagedOutputs] = []
_PARTIAL: set[Path] = set()
_COMMITS = [0]


@contextlib.contextmanager
def committing():
    """Mark the renaming of finished outputs onto their targets: :func:`discard_open_outputs`
    leaves everything alone meanwhile (the outputs are all written a moment later)."""
    _COMMITS[0] += 1
    try:
        yield
    finally:
        _COMMITS[0] -= 1


def track_partial(path) -> None:
    """Record a file or folder being written under a temporary name (a bag), deleted by
    :func:`discard_open_outputs`; :func:`forget_partial` once it is renamed or removed."""
    _PARTIAL.add(Path(path))


def forget_partial(path) -> None:
    """The partial output ``path`` is no longer one (see :func:`track_partial`)."""
    _PARTIAL.discard(Path(path))


def discard_open_outputs() -> bool:
    """Delete the temporary files of every open :class:`StagedOutputs` and every tracked
    partial output (an interrupt's cleanup, when no ``__exit__`` will run); False, deleting
    nothing, while finished outputs are being renamed onto their targets (:func:`committing`).

    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> staged = StagedOutputs().__enter__()
    >>> _ = staged.path_for(folder / "a.txt").write_text("hello")
    >>> discard_open_outputs(), sorted(folder.iterdir())
    (True, [])
    >>> staged.__exit__(None, None, None)   # nothing left to rename
    """
    if _COMMITS[0]:
        return False
    for staged in list(_OPEN):
        for temporary, _target in staged._pending:
            temporary.unlink(missing_ok=True)
        staged._pending.clear()
    for path in list(_PARTIAL):
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
        _PARTIAL.discard(path)
    return True


#: zlib level for PNG outputs: 1 is several times faster than Pillow's 6 on big maps, and
#: abstractions (large flat leaves) compress well at any level.
_PNG_COMPRESSION = 1


def _new_file_beside(folder: Path, name: str) -> Path:
    """Create a new empty file ``folder/.NAME.XXXXXXXX.part`` and return its path.

    Like :func:`tempfile.mkstemp` (``O_EXCL``: never an existing file) but with mode
    ``0o666``, which the kernel reduces by the umask exactly as for any file a program
    creates, so outputs get the usual mode with no need to read (or change) the umask.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    while True:
        temporary = folder / f".{name}.{secrets.token_hex(4)}.part"
        try:
            os.close(os.open(temporary, flags, 0o666))
        except FileExistsError:
            continue
        return temporary
