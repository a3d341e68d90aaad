"""Campaigns on a real Dask cluster and across an interruption give the CSV of a serial run.

The cluster is a `dask scheduler` and two `dask worker` processes on 127.0.0.1 (loopback only,
no dashboard, one thread each), started and stopped here. Nothing waits on a wall-clock
deadline shorter than a generous overall timeout: the machine may be busy.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import quadavoid
from quadavoid.sim.campaign import WALL_FIELDS, run_campaign_folder
from quadavoid.sim.executors import ExecutorOptions
from quadavoid.sim.journal import FLIGHTS_FILE, staging_dir

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.slow

SCENES, SEED, CONTROLLERS = 4, 3, ("fuzzy", "none")
TIMEOUT_S = 900.0  # overall bound on any wait: generous, only there so a hang cannot last forever


def _default_sigint() -> None:
    """In the child before exec: SIGINT back to its default. A test run started in the
    background inherits SIGINT ignored (as a non-interactive shell starts `cmd &`), and Python
    installs no KeyboardInterrupt handler for an ignored SIGINT: the interruption tests would
    then interrupt nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _env() -> dict[str, str]:
    """The environment for child processes: they import this same quadavoid."""
    env = dict(os.environ)
    here = Path(quadavoid.__file__).parent
    if here.name == "quadavoid":  # imported through a folder holding the package: pass it on
        env["PYTHONPATH"] = os.pathsep.join(
            [str(here.parent), *filter(None, [env.get("PYTHONPATH")])]
        )
    return env


def _poll(check, what: str, timeout: float = TIMEOUT_S, every: float = 0.2):
    t0 = time.monotonic()
    while True:
        value = check()
        if value:
            return value
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(every)


def _csv_rows(path: Path) -> list[dict[str, str]]:
    """flights.csv without the wall-time columns (all that may differ between two runs)."""
    with path.open(newline="") as f:
        return [{k: v for k, v in r.items() if k not in WALL_FIELDS} for r in csv.DictReader(f)]


@contextlib.contextmanager
def dask_cluster(tmp: Path, workers: int = 2):
    """`dask scheduler` + `workers` × `dask worker` on 127.0.0.1; yields the address and the
    worker processes (worker ``wK`` is the K-th)."""
    env = _env()
    sched_file = tmp / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs: list[subprocess.Popen] = []
    logs = []
    try:
        log = (tmp / "scheduler.log").open("w")
        logs.append(log)
        procs.append(
            subprocess.Popen(
                [*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                 "--scheduler-file", str(sched_file)],
                env=env, stdout=log, stderr=subprocess.STDOUT,
            )
        )  # fmt: skip

        def address():
            if procs[0].poll() is not None:
                raise AssertionError(f"scheduler exited: {(tmp / 'scheduler.log').read_text()}")
            try:
                return json.loads(sched_file.read_text())["address"]
            except (OSError, ValueError, KeyError):
                return None

        addr = _poll(address, "the scheduler file")
        assert addr.startswith("tcp://127.0.0.1:")
        for k in range(workers):
            log = (tmp / f"worker{k}.log").open("w")
            logs.append(log)
            # No nanny: the worker is this very process, so killing it loses the worker.
            procs.append(
                subprocess.Popen(
                    [*dask, "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                     "--no-dashboard", "--host", "127.0.0.1", "--no-nanny", "--name", f"w{k}"],
                    env=env, stdout=log, stderr=subprocess.STDOUT,
                )
            )  # fmt: skip
        with distributed.Client(addr, timeout=TIMEOUT_S) as client:
            client.wait_for_workers(workers, timeout=TIMEOUT_S)
        yield addr, procs[1:]
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for log in logs:
            log.close()


@pytest.fixture(scope="module")
def serial_csv(tmp_path_factory) -> list[dict[str, str]]:
    out = tmp_path_factory.mktemp("serial") / "out"
    run_campaign_folder(out, SCENES, seed=SEED, controllers=CONTROLLERS)
    rows = _csv_rows(out / "flights.csv")
    assert len(rows) == SCENES * len(CONTROLLERS)
    return rows


def test_a_dask_cluster_gives_the_serial_csv(tmp_path, serial_csv):
    with dask_cluster(tmp_path) as (addr, _workers):
        out = tmp_path / "out"
        result = run_campaign_folder(
            out,
            SCENES,
            seed=SEED,
            controllers=CONTROLLERS,
            executor=ExecutorOptions.from_cluster(addr),
        )
    assert _csv_rows(out / "flights.csv") == serial_csv
    assert result.summary["executor"] == f"dask scheduler {addr}"
    assert json.loads((out / "summary.json").read_text())["controllers"] == json.loads(
        json.dumps(result.summary["controllers"])
    )


def test_a_lost_worker_loses_no_flight_and_counts_none_twice(tmp_path, serial_csv):
    with dask_cluster(tmp_path) as (addr, workers):
        killed: dict[str, object] = {}
        with distributed.Client(addr, timeout=TIMEOUT_S) as spy:

            def kill_one_busy_worker(_row):
                if killed:
                    return
                # The first flights are back; kill a worker that holds a task right now.
                info = spy.scheduler_info()["workers"]
                busy = [w for w, keys in spy.processing().items() if keys]
                if not busy:
                    return  # try again at the next flight
                victim = workers[int(info[busy[0]]["name"][1:])]
                killed["tasks"] = list(spy.processing()[busy[0]])
                victim.send_signal(signal.SIGKILL)
                victim.wait()
                killed["worker"] = busy[0]

            out = tmp_path / "out"
            run_campaign_folder(
                out,
                SCENES,
                seed=SEED,
                controllers=CONTROLLERS,
                executor=ExecutorOptions.from_cluster(addr),
                on_flight=kill_one_busy_worker,
            )
            assert killed.get("tasks"), "no worker was busy when flights came back"
            assert killed["worker"] not in spy.scheduler_info()["workers"]  # it was lost
    rows = _csv_rows(out / "flights.csv")
    keys = [(r["scene"], r["controller"]) for r in rows]
    assert len(keys) == len(set(keys)) == SCENES * len(CONTROLLERS)  # each flight exactly once
    assert rows == serial_csv


_ENTRY = textwrap.dedent(
    """
    import sys

    from quadavoid.sim.campaign import run_campaign_folder
    from quadavoid.sim.executors import ExecutorOptions

    if __name__ == "__main__":  # the spawned workers import this file too
        out, scenes, seed, workers, controllers = sys.argv[1:6]
        try:
            run_campaign_folder(
                out, int(scenes), seed=int(seed), controllers=tuple(controllers.split(",")),
                executor=ExecutorOptions(workers=int(workers)),
            )
        except KeyboardInterrupt:
            sys.exit(130)
    """
)


def test_an_interrupted_campaign_resumes_to_the_uninterrupted_csv(tmp_path, serial_csv):
    out = tmp_path / "out"
    entry = tmp_path / "entry.py"
    entry.write_text(_ENTRY)
    journal = staging_dir(out) / FLIGHTS_FILE
    proc = subprocess.Popen(
        [sys.executable, str(entry), str(out), str(SCENES), str(SEED), "2", ",".join(CONTROLLERS)],
        env=_env(),
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    try:

        def streamed():
            if proc.poll() is not None:
                raise AssertionError(
                    f"campaign ended before the interruption: {proc.stderr.read()}"
                )
            return journal.is_file() and len(journal.read_text().splitlines()) - 1 >= 2

        _poll(streamed, "two flights in the staging flights.csv")
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=TIMEOUT_S) == 130, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not out.exists()  # nothing published
    partial = _csv_rows(journal)
    assert 2 <= len(partial) < SCENES * len(CONTROLLERS)  # stopped part-way, flights kept
    flown = []
    result = run_campaign_folder(
        out, SCENES, seed=SEED, controllers=CONTROLLERS, resume=True, on_flight=flown.append
    )
    assert len(flown) == SCENES * len(CONTROLLERS) - len(partial)  # only what was missing
    assert result.summary["flights_resumed"] == len(partial)
    assert _csv_rows(out / "flights.csv") == serial_csv
    assert not staging_dir(out).exists()
