"""Speed of the study runner: 2 Dask workers against 1, and the cost of a chunk as a Dask task.

In one run, on the same basin study (fresh stores each time), measures:
- serial: the chunks computed in this process, no Dask (the compute alone);
- 1 worker and 2 workers: a running LocalCluster (started and warmed up before the
  clock starts: pinocchio imported, the robot loaded), all chunks as tasks;
and prints the speed-up of 2 workers over 1 and the overhead per chunk: from the
workers' own compute times (Dask's task stream), (workers x wall time - compute
time) / chunks, and against the serial run, (1-worker time - serial time) / chunks.
The stores of all runs are compared bit for bit. The machine is shared: timings
are noisy, so the runs are repeated and the best (least disturbed) times reported
beside the medians.

    python benchmarks/bench_studies.py --cells 12 --chunk 3 --strides 3 --repeat 5
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import tempfile
import time
from pathlib import Path

from bundleimpact.studies import Study, run_study


def basin(cells: int, chunk: int, strides: int) -> Study:
    return Study.from_dict({
        "study": {"name": "bench_basin", "kind": "basin", "robot": "compass_gait"},
        "fixed": {"slope": math.radians(3.0), "swing_rate": -0.37737},
        "axes": {"stance_angle": {"start": 0.1, "stop": 0.35, "num": cells, "chunk": chunk},
                 "stance_rate": {"start": -1.6, "stop": -0.6, "num": cells, "chunk": chunk}},
        "compute": {"strides": strides},
    })


def files(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def warm(client) -> None:  # noqa: ANN001
    from bundleimpact.studies.cells import load_robot

    client.run(lambda: load_robot("compass_gait", ()) and None)


def main(cells: int, chunk: int, strides: int, repeat: int) -> None:
    from distributed import Client, LocalCluster, get_task_stream

    study = basin(cells, chunk, strides)
    n = len(study.chunks())
    print(f"{study!r}: {cells * cells} cells, {strides} strides at most; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}")
    serial, one, two, stores = [], [], [], []
    overhead: dict[int, list[float]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeat):
            stores.append(Path(tmp) / f"serial{r}")
            serial.append(run_study(study, stores[-1], scheduler="serial").seconds)
            for workers, times in ((1, one), (2, two)):
                t0 = time.perf_counter()
                with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, Client(cluster) as client:
                    warm(client)
                    start = time.perf_counter() - t0
                    stores.append(Path(tmp) / f"w{workers}_{r}")
                    with get_task_stream(client=client) as stream:
                        times.append(run_study(study, stores[-1], scheduler=cluster.scheduler_address).seconds)
                    busy = sum(ss["stop"] - ss["start"] for task in stream.data for ss in task["startstops"]
                               if ss["action"] == "compute")
                    overhead[workers].append((workers * times[-1] - busy) / n)
            print(f"run {r + 1}: serial {serial[-1]:.2f} s, 1 worker {one[-1]:.2f} s, 2 workers {two[-1]:.2f} s "
                  f"(speed-up {one[-1] / two[-1]:.2f}x; cluster start {start:.1f} s; overhead per chunk "
                  f"{overhead[1][-1] * 1e3:.0f} / {overhead[2][-1] * 1e3:.0f} ms on 1 / 2 workers)")
        reference = files(stores[0])
        same = all(files(s) == reference for s in stores[1:])
    best = [min(t) for t in (serial, one, two)]
    print(f"median of {repeat}: serial {statistics.median(serial):.2f} s, 1 worker {statistics.median(one):.2f} s, "
          f"2 workers {statistics.median(two):.2f} s")
    print(f"speed-up of 2 workers over 1: {statistics.median(one) / statistics.median(two):.2f}x (median), "
          f"{best[1] / best[2]:.2f}x (best times)")
    print(f"overhead per chunk ({n} chunks), workers x wall - compute: {min(overhead[1]) * 1e3:.1f} ms on 1 worker, "
          f"{min(overhead[2]) * 1e3:.1f} ms on 2 (least); {statistics.median(overhead[1]) * 1e3:.1f} / "
          f"{statistics.median(overhead[2]) * 1e3:.1f} ms (median)")
    print(f"1 worker against serial: {(best[1] - best[0]) / n * 1e3:.1f} ms per chunk (best times), "
          f"{(statistics.median(one) - statistics.median(serial)) / n * 1e3:.1f} ms (median)")
    print(f"all {len(stores)} stores identical bit for bit: {same}")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cells", type=int, default=12, help="cells along each of the two axes (12)")
    p.add_argument("--chunk", type=int, default=3, help="cells of a chunk along each axis (3)")
    p.add_argument("--strides", type=int, default=3, help="strides per cell at most (3)")
    p.add_argument("--repeat", type=int, default=5, help="repetitions (5)")
    a = p.parse_args()
    main(a.cells, a.chunk, a.strides, a.repeat)
