"""Signals and concurrent writers never leave half-written or mixed outputs.

The commands build their output folder in a hidden staging sibling and publish it with one
rename. These tests interrupt real CLI processes (``python -m quadavoid.cli``) while the staging
folder is being computed and while it is being written, and race two writers for one output.
No test depends on wall-clock deadlines: they poll the file system with a generous overall
timeout and act on what they see.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

TIMEOUT_S = 900.0  # overall bound of one poll; generous for a loaded 2-core machine


def _default_sigint() -> None:
    """In the child before exec: SIGINT back to its default. A test run started in the
    background inherits SIGINT ignored (as a non-interactive shell starts `cmd &`), and Python
    installs no KeyboardInterrupt handler for an ignored SIGINT: the interruption tests would
    then interrupt nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    env = dict(os.environ, HOME=str(cwd / "home"), QUADAVOID_DEBUG="0")
    return subprocess.Popen(
        [sys.executable, "-m", "quadavoid.cli", *args],
        cwd=cwd,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )


def _staging(parent: Path, name: str) -> list[Path]:
    return sorted(parent.glob(f".{name}.staging-*"))


def _wait_for(predicate, proc: subprocess.Popen, what: str) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not predicate():
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the run ended (exit {proc.returncode}) before {what}: {err[-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.02)


def _files_in_staging(parent: Path, name: str) -> bool:
    return any(any(p.rglob("*.*")) for p in _staging(parent, name))


def _assert_interrupted_cleanly(proc: subprocess.Popen, sig: int, parent: Path, name: str):
    _, err = proc.communicate(timeout=TIMEOUT_S)
    expected = 130 if sig == signal.SIGINT else 143
    assert proc.returncode == expected, err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert not (parent / name).exists(), "a half-written output was published"
    assert _staging(parent, name) == [], "the staging folder was left behind"
    leftovers = [p.name for p in parent.iterdir() if p.name not in ("home",)]
    assert leftovers == [], leftovers


@pytest.mark.data
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("phase", ["compute", "write"])
def test_reconstruct_interrupted_leaves_nothing(dataset, tmp_path, sig, phase):
    kitti = dataset("kitti_odometry_07_frames0000-0059")
    proc = _start(["reconstruct", str(kitti), "--step", "4", "--out", "rec"], tmp_path)
    if phase == "compute":
        _wait_for(lambda: bool(_staging(tmp_path, "rec")), proc, "the staging folder")
    else:
        _wait_for(lambda: _files_in_staging(tmp_path, "rec"), proc, "the first written file")
    proc.send_signal(sig)
    _assert_interrupted_cleanly(proc, sig, tmp_path, "rec")


def _journal_rows(parent: Path, name: str) -> int:
    csv = parent / f".{name}.partial" / "flights.csv"
    return max(0, len(csv.read_text().splitlines()) - 1) if csv.is_file() else 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("phase", ["compute", "write"])
def test_campaign_interrupted_publishes_nothing_and_resumes(tmp_path, sig, phase):
    """An interrupted campaign publishes nothing; its hidden journal (.NAME.partial, the resume
    point) is all that stays, and --resume completes it into the folder an uninterrupted run
    writes."""
    args = ["campaign", "--scenes", "6", "--controllers", "fuzzy,none", "--workers", "2"]
    proc = _start([*args, "--out", "camp"], tmp_path)
    journal = tmp_path / ".camp.partial"
    if phase == "compute":
        _wait_for(journal.is_dir, proc, "the campaign's journal")
    else:
        _wait_for(lambda: _journal_rows(tmp_path, "camp") >= 1, proc, "the first flight row")
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == (130 if sig == signal.SIGINT else 143), err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "--resume" in lines[0], err
    assert not (tmp_path / "camp").exists(), "a half-written campaign was published"
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "home") == [".camp.partial"]
    again = _start([*args, "--resume", "camp"], tmp_path)
    _, err = again.communicate(timeout=TIMEOUT_S)
    assert again.returncode == 0, err
    assert not journal.exists()
    rows = (tmp_path / "camp" / "flights.csv").read_text().splitlines()
    assert len(rows) == 1 + 6 * 2  # the header and every flight exactly once
    assert (tmp_path / "camp" / "summary.json").is_file()


@pytest.mark.parametrize("rounds", [3])
def test_two_concurrent_writers_one_wins_nothing_mixed(tmp_path, rounds):
    """Two `dataset synth` runs into the same --out: exactly one publishes, the other says
    "already exists"; the published folder is one run's complete output."""
    for k in range(rounds):
        cwd = tmp_path / f"round{k}"
        cwd.mkdir()
        common = ["dataset", "synth", "--scene", "empty", "--frames", "3", "--out", "scene"]
        a = _start([*common, "--seed", "1"], cwd)
        b = _start([*common, "--seed", "2"], cwd)
        results = [(p, *p.communicate(timeout=TIMEOUT_S)) for p in (a, b)]
        codes = sorted(p.returncode for p, _, _ in results)
        assert codes == [0, 2], [(p.returncode, err) for p, _, err in results]
        loser_err = next(err for p, _, err in results if p.returncode == 2)
        assert "already exists" in loser_err
        assert "Traceback" not in loser_err
        assert _staging(cwd, "scene") == []
        from quadavoid.datasets import load_scene

        scene = load_scene(cwd / "scene")
        assert len(scene) == 3
        # One run's frames, not a mix: every image decodes and the checksums in scene.json
        # (written by the same run as the images) all match.
        from quadavoid.datasets import verify_scene

        report = verify_scene(cwd / "scene")
        assert report["ok"], report["problems"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_shutdown_exits_at_once_without_a_traceback(tmp_path, sig):
    """After the command has ended, the interpreter's shutdown (here an exit hook that blocks,
    as joining worker processes does) is ended by a signal at once, with the signal's exit
    code and no traceback."""
    code = (
        "import atexit, sys, time\n"
        "from quadavoid.cli import main\n"
        "def blocking_exit_hook():\n"
        "    print('shutting down', flush=True)\n"
        "    time.sleep(600)\n"
        "atexit.register(blocking_exit_hook)\n"
        "main(['dataset', 'list', '--json'])\n"
    )
    env = dict(os.environ, HOME=str(tmp_path / "home"), QUADAVOID_DEBUG="0")
    proc = subprocess.Popen(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint,
    )  # fmt: skip
    lines = []
    _wait_for(lambda: (lines.append(proc.stdout.readline()) or "shutting down" in lines[-1]),
              proc, "the shutdown")  # fmt: skip
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == (130 if sig == signal.SIGINT else 143), err
    assert "Traceback" not in err, err
