"""Running a study: its missing chunks as tasks on Dask (or in this process), each written as it completes.

``scheduler="local"`` (the default) starts a `distributed.LocalCluster` in this
process (the scheduler in-process, ``n_workers`` worker processes of one thread)
and closes it at the end; an address (``"tcp://host:8786"``) uses a running Dask
cluster; ``"serial"`` computes the chunks here, in order. Tasks are whole chunks.
Only this process writes the store, as each result arrives, so a chunk is written
once even when Dask reruns the task of a killed worker; a chunk's bits do not
depend on where or when it ran, so every schedule gives the store a serial run gives.
Interrupting a run (Ctrl-C) keeps the chunks written; running it again resumes.
The LocalCluster starts its workers with ``spawn``: a script that runs a study
needs the usual ``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bundleimpact import _inputs as inputs
from bundleimpact.errors import InvalidInputError
from bundleimpact.studies.cells import compute_chunk
from bundleimpact.studies.spec import Study, StudyError, load_spec
from bundleimpact.studies.store import NUMBERS, Store, versions, writer_lock


@dataclass(frozen=True)
class RunReport:
    """What a run did.

    Attributes:
        path: The store.
        total: Chunks in the study.
        skipped: Chunks already in the store (not computed again).
        computed: Chunks computed and written by this run.
        seconds: Wall time of the run [s], cluster start included.
        scheduler: "serial", "local" or the address used.
    """

    path: Path
    total: int
    skipped: int
    computed: int
    seconds: float
    scheduler: str


def run_study(
    study: Study,
    store: str | os.PathLike,
    *,
    scheduler: str = "local",
    n_workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> RunReport:
    """Compute the chunks of ``study`` missing from ``store`` and write them there as they complete.

    Args:
        study: The study.
        store: The Zarr store's folder: made if absent, resumed if it holds this study.
        scheduler: "local" (a LocalCluster of ``n_workers`` processes), "serial", or a Dask scheduler address.
        n_workers: Worker processes of the LocalCluster (one thread each).
        progress: Called with (chunks in the store, chunks in all) after every chunk written.

    Raises:
        StudyError: ``store`` is not a path or holds another study; a bad ``scheduler``, ``n_workers`` or
            ``progress``; no scheduler at the
            address; a Dask worker with other versions of the packages that make the numbers; a chunk whose task
            killed its worker again and again.
    """
    if not isinstance(study, Study):
        raise StudyError(f"study must be a Study (see load_spec), got {type(study).__name__}")
    if not isinstance(scheduler, str) or not scheduler:
        raise StudyError(f"scheduler must be 'local', 'serial' or a Dask scheduler address, got {scheduler!r}")
    try:
        n_workers = inputs.count(n_workers, "n_workers")
    except InvalidInputError as exc:
        raise StudyError(str(exc)) from None
    if not isinstance(store, str | os.PathLike) or not os.fspath(store):
        raise StudyError(f"store must be the path of the study's Zarr folder, got {store!r}")
    if progress is not None and not callable(progress):
        raise StudyError(f"progress must be None or a callable progress(done, total), got {type(progress).__name__}")
    start = time.perf_counter()
    with writer_lock(store):
        fresh = not os.path.lexists(store)  # made by this run: removed again if it fails before its first chunk
        target = Store(study, store)
        todo = target.missing()
        total = len(study.chunks())
        done = total - len(todo)

        def written(index: tuple[int, ...], arrays: dict) -> None:
            nonlocal done
            target.write(index, arrays)
            done += 1
            if progress is not None:
                progress(done, total)

        try:
            if scheduler == "serial" or not todo:
                for index in todo:
                    written(*compute_chunk(study.to_dict(), index))
            else:
                _run_dask(study, todo, written, scheduler, n_workers)
        except BaseException:
            if fresh and done == 0:  # no result in it: an empty store left behind would look like a study begun
                shutil.rmtree(store, ignore_errors=True)
            raise
        return RunReport(Path(store), total, total - len(todo), len(todo), time.perf_counter() - start,
                         scheduler)


CONNECT_TIMEOUT = 10.0
"""How long [s] a run waits for the Dask scheduler at the address it was given."""


def _run_dask(study: Study, todo: list[tuple[int, ...]], written: Callable, scheduler: str, n_workers: int) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
        from distributed.scheduler import KilledWorker
    except ImportError:
        raise StudyError("running on Dask needs the 'study' extra: pip install 'bundleimpact[study]' "
                         "(or scheduler='serial')") from None
    spec, tag = study.to_dict(), study.digest[:16]
    with contextlib.ExitStack() as stack:
        if scheduler == "local":
            cluster = stack.enter_context(LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                                       dashboard_address=":0", silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(scheduler, timeout=CONNECT_TIMEOUT))
            except (OSError, TimeoutError, ValueError) as exc:
                raise StudyError(f"no Dask scheduler at {scheduler!r} ({type(exc).__name__}: {exc}); "
                                 "give 'local', 'serial' or the address of a running scheduler") from None
        here = {d: v for d, v in versions().items() if d in NUMBERS}
        for worker, theirs in client.run(versions).items():
            other = [f"{d} {theirs.get(d)} (here {v})" for d, v in here.items() if theirs.get(d) != v]
            if other:
                raise StudyError(f"Dask worker {worker} has {', '.join(other)}: its cells would not be this "
                                 "process's numbers; install the same versions on the workers")
        futures = [client.submit(compute_chunk, spec, index, pure=False,
                                 key=f"bundleimpact-study-{tag}-{'.'.join(map(str, index))}") for index in todo]
        try:
            for future in as_completed(futures):
                try:
                    index, arrays = future.result()
                except KilledWorker:
                    raise StudyError(f"task {future.key} killed its worker again and again (out of memory?); "
                                     "the chunks written so far are kept: rerun to resume") from None
                written(tuple(index), arrays)
                future.release()
        finally:
            client.cancel([f for f in futures if not f.done()])


def study(
    spec: Study | str | os.PathLike | dict[str, Any],
    store: str | os.PathLike,
    *,
    scheduler: str = "local",
    n_workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> RunReport:
    """Run a study given as a `Study`, a TOML file or its tables (see `run_study`).

    Raises:
        StudyError: a bad description, or see `run_study`.
    """
    if isinstance(spec, dict):
        spec = Study.from_dict(spec)
    elif not isinstance(spec, Study):
        spec = load_spec(spec)
    return run_study(spec, store, scheduler=scheduler, n_workers=n_workers, progress=progress)
