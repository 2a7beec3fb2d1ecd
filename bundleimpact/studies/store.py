"""A study's results in a Zarr store: one Zarr chunk per study chunk, written once, then marked done.

Layout (Zarr format 2 with consolidated metadata, loadable with ``xarray.open_zarr(path)``):

- a coordinate array per axis (its dimension named in ``_ARRAY_DIMENSIONS``, as xarray reads),
  written when the store is made;
- an array per output of the kind, chunked like the study, compressed (Zarr's default zstd),
  filled with the kind's fill value where a chunk is not computed yet;
- group attributes ``study`` (`Study.to_dict`), ``study_digest`` and ``versions``;
- ``chunk_done`` (dimensions ``<axis>_chunk``, one Zarr chunk per study chunk): 1 once the
  study chunk's data is written, written after it (0 before).

Zarr's local store writes every chunk file to a temporary name and renames it, so a
reader sees a chunk whole or not at all; a chunk without its marker (a run killed
between the data and the marker) counts as missing and is computed again, to the same bits.

One process writes a store at a time: `writer_lock` holds an exclusive lock (``flock``) on a
sibling file ``.<name>.lock`` for the whole run, so a second run of the same store is refused in
one line instead of computing and writing the same chunks twice; the kernel drops the lock when
its process ends, killed or not, so no stale lock is ever left behind.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import importlib.metadata
import json
import os
import platform
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from bundleimpact.studies.spec import UNITS, Study, StudyError

DIMS = "_ARRAY_DIMENSIONS"
"""The attribute by which xarray names an array's dimensions in Zarr format 2."""

MARKERS = "chunk_done"
"""The store's array of chunk-done markers."""


def versions() -> dict[str, str]:
    """Versions of Python and of the packages whose code or format makes the numbers (the store's ``versions``)."""
    out = {"python": platform.python_version()}
    for dist in ("bundleimpact", "pin", "numpy", "scipy", "zarr", "numcodecs", "dask", "distributed"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


NUMBERS = ("bundleimpact", "pin", "numpy", "scipy")
"""The packages whose versions make a cell's bits: a store is resumed only under the same versions."""


class Store:
    """The Zarr store of one study: made on first use, refused if it holds another study.

    Args:
        study: The study.
        path: The store's folder (made if absent).

    Raises:
        StudyError: the folder holds a different study, is not a study store, or was made with other versions of
            the packages in `NUMBERS` (resuming would mix their numbers).
    """

    def __init__(self, study: Study, path: str | os.PathLike) -> None:
        import zarr

        self.study, self.path = study, Path(path)
        self.group: Any  # the zarr.Group (typed loosely: zarr's item types are a union of nodes)
        if self.path.exists() and not self.path.is_dir():
            raise StudyError(f"store {str(self.path)!r} is a file, not a folder")
        if self.path.is_dir() and any(self.path.iterdir()):
            self._check()
            self.group = zarr.open_group(self.path, mode="r+")
        else:
            self.group = self._create()

    def _check(self) -> None:
        meta = self.path / ".zattrs"
        try:
            attrs = json.loads(meta.read_text())
            digest, stored = attrs["study_digest"], attrs["study"]
        except (OSError, ValueError, KeyError, TypeError):
            raise StudyError(f"store {str(self.path)!r} is not the store of a study (no readable .zattrs with "
                             "its description); give another path or remove it") from None
        if digest != self.study.digest:
            changed = sorted(k for k in set(stored) | set(self.study.to_dict())
                             if stored.get(k) != self.study.to_dict().get(k))
            raise StudyError(f"store {str(self.path)!r} holds another study ({stored.get('study', {}).get('name')!r}, "
                             f"differing in {', '.join(changed) or 'its digest'}); give another path or remove it")
        here, then = versions(), attrs.get("versions", {})
        other = [f"{d} {then.get(d)} (here {here[d]})" for d in NUMBERS if then.get(d) != here[d]]
        if other:
            raise StudyError(f"store {str(self.path)!r} was made with {', '.join(other)}: resuming would mix their "
                             "numbers; give another path or use those versions")
        if not (self.path / ".zmetadata").is_file():
            raise StudyError(f"store {str(self.path)!r} is incomplete (no .zmetadata); give another path or remove it")

    def _create(self) -> Any:
        """Make the store in a temporary sibling folder and rename it into place (a crash leaves no half store)."""
        import zarr

        self.path.parent.mkdir(parents=True, exist_ok=True)
        final, self.path = self.path, self.path.with_name(f".{self.path.name}.{uuid.uuid4().hex}.partial")
        try:
            self._build()
            os.replace(self.path, final)  # replaces an empty folder of that name, atomically
        except BaseException:
            shutil.rmtree(self.path, ignore_errors=True)
            raise
        finally:
            self.path = final
        return zarr.open_group(self.path, mode="r+")

    def _build(self) -> None:
        import zarr

        group = zarr.open_group(self.path, mode="w-", zarr_format=2, attributes={
            "study": self.study.to_dict(), "study_digest": self.study.digest, "versions": versions()})
        for axis in self.study.axes:
            coord = group.create_array(axis.name, shape=(len(axis.values),), dtype="float64", fill_value=np.nan,
                                       attributes={"units": UNITS[axis.name], DIMS: [axis.name]})  # NaN fill:
            # zarr's default 0.0 would be decoded by xarray as a missing value, a 0.0 on an axis read back as nan
            coord[:] = np.array(axis.values)
        for name, dtype, fill, description in self.study.outputs:
            group.create_array(name, shape=self.study.shape, chunks=self.study.chunk_shape, dtype=dtype,
                               fill_value=fill, attributes={"description": description, DIMS: list(self.study.dims)})
        group.create_array(MARKERS, shape=self.study.chunk_grid, chunks=(1,) * len(self.study.axes), dtype="int8",
                           fill_value=0, attributes={"description": "1 once the study chunk is written whole, else 0",
                                                     DIMS: [f"{d}_chunk" for d in self.study.dims]})
        zarr.consolidate_metadata(self.path)  # the metadata is final: data writes never touch it

    # ------------------------------------------------------------------ chunks
    def missing(self) -> list[tuple[int, ...]]:
        """The chunks not written whole yet, in C order."""
        done = self.group[MARKERS][...]
        return [i for i in self.study.chunks() if not done[i]]

    def write(self, index: tuple[int, ...], arrays: dict[str, np.ndarray]) -> None:
        """Write chunk ``index`` (every output), then its marker (a temporary file renamed into place).

        Raises:
            StudyError: ``arrays`` lacks an output or has the wrong shape or dtype.
        """
        slices = self.study.chunk_slices(index)
        shape = tuple(s.stop - s.start for s in slices)
        for name, dtype, _, _ in self.study.outputs:
            a = arrays.get(name)
            if not isinstance(a, np.ndarray) or a.shape != shape or a.dtype != np.dtype(dtype):
                raise StudyError(f"chunk {index}: output {name!r} must be a {dtype} array of shape {shape}")
        for name, *_ in self.study.outputs:
            self.group[name][slices] = arrays[name]
        self.group[MARKERS][index] = 1

    def read(self, name: str) -> np.ndarray:
        """The whole array of output or axis ``name`` (fill values where not computed)."""
        return self.group[name][...]


def lock_path(path: str | os.PathLike) -> Path:
    """The lock file of the store at ``path``: ``.<name>.lock`` beside it (it exists before the store does)."""
    path = Path(path).absolute()
    if not path.name:
        raise StudyError(f"a store needs a folder name, got {os.fspath(path)!r}")
    return path.with_name(f".{path.name}.lock")


@contextlib.contextmanager
def writer_lock(path: str | os.PathLike) -> Iterator[None]:
    """Hold the store's writer lock for the block; refuse at once if another process holds it.

    Raises:
        StudyError: another process is writing this store (its process id is named).
    """
    lock = lock_path(path)
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise StudyError(f"cannot make the lock file {str(lock)!r} of store {os.fspath(path)!r}: "
                         f"{exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            raise StudyError(f"store {os.fspath(path)!r} is being written by another run (process {holder}); "
                             "wait for it to end, or give another store path") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)  # closing drops the lock


def open_result(path: str | os.PathLike) -> Any:
    """A study's store as an `xarray.Dataset` (lazy, dask-backed), its description in ``attrs``.

    Raises:
        StudyError: no study store at ``path``.
    """
    import xarray

    if not (Path(path) / ".zmetadata").is_file():
        raise StudyError(f"no study store at {os.fspath(path)!r}")
    return xarray.open_zarr(path, consolidated=True, mask_and_scale=False)
