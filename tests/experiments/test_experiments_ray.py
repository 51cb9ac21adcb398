"""scripts/experiments on Ray (issue 17): a worker killed mid-trial costs a retry, not the
trial; workers that cannot start end the run with their reason. (That Ray workers plan what
one plain process plans is checked on the quick run, test_experiments_quick.py.)"""
from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Iterator

import pytest

from proc_sockets import LOOPBACK, bound_sockets, descendants, socket_inodes

REPO_ROOT = Path(__file__).resolve().parents[2]


def _lines(path: Path) -> list[dict]:
    return [json.loads(ln) for ln in path.read_text().splitlines()]


def _trials(path: Path) -> list[dict]:
    return [r for r in _lines(path) if r["type"] == "trial"]


@contextlib.contextmanager
def _one_trial_run(results: Path, env: dict[str, str] | None = None
                   ) -> Iterator[subprocess.Popen]:
    """scripts/experiments planning one short direct kettle trial into `results`; stopped
    (SIGINT) if the test leaves before it ends."""
    proc = subprocess.Popen([str(REPO_ROOT / "scripts" / "experiments"), "--scenes",
                             "kettle_counter", "--thetas-deg", "30", "--methods", "direct",
                             "--seeds", "1", "--jobs", "1", "--time-limit-s", "5",
                             "--results", str(results)], cwd=REPO_ROOT, text=True, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            proc.communicate(timeout=60)


def _trial_started(proc: subprocess.Popen, log: Path) -> int:
    """Wait (up to 120 s) for the run's first trial to start; its worker's pid."""
    deadline = time.monotonic() + 120
    while True:
        started = re.search(r"trial started: .* \(pid (\d+)\)",
                            log.read_text() if log.exists() else "")
        if started:
            return int(started.group(1))
        assert time.monotonic() < deadline and proc.poll() is None, "no trial started"
        time.sleep(0.1)


@pytest.mark.slow
def test_a_worker_killed_mid_trial_gets_its_trial_planned_again(tmp_path: Path) -> None:
    results = tmp_path / "r.jsonl"
    with _one_trial_run(results) as proc:
        killed_pid = _trial_started(proc, results.with_suffix(".log"))
        os.kill(killed_pid, signal.SIGKILL)   # mid-trial: it builds the scene, then plans
        _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err[-3000:]
    (trial,) = _trials(results)
    assert trial["attempts"] == 2, trial
    assert trial["worker_pid"] != killed_pid
    assert trial["success"] and trial["valid"] is True, trial["failure"]
    assert "retried after their worker died: kettle_counter 30 deg direct seed 0" in err
    assert results.with_suffix(".log").read_text().count(
        "trial started: kettle_counter 30 deg direct") == 2


def test_a_worker_that_cannot_start_ends_the_run_with_the_reason(tmp_path: Path) -> None:
    """Workers that die starting (here: their log file cannot be opened, a directory stands
    in its place) end the run with exit 1 and the cause, instead of being replaced forever."""
    (tmp_path / "r.log").mkdir()
    run = subprocess.run([str(REPO_ROOT / "scripts" / "experiments"), "--scenes",
                          "kettle_counter", "--thetas-deg", "30", "--methods", "direct",
                          "--seeds", "1", "--jobs", "1", "--results", str(tmp_path / "r.jsonl")],
                         cwd=REPO_ROOT, text=True, capture_output=True, timeout=180)
    assert run.returncode == 1, run.stderr[-3000:]
    assert "3 trial workers in a row failed to start" in run.stderr, run.stderr[-3000:]
    assert "IsADirectoryError" in run.stderr, run.stderr[-3000:]
    assert _trials(tmp_path / "r.jsonl") == []


def test_a_local_run_listens_on_loopback_only(tmp_path: Path) -> None:
    """A run without --address starts its own Ray instance: none of its processes (driver,
    GCS, raylet, workers, agents) may accept connections from other machines."""
    results = tmp_path / "r.jsonl"
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    with _one_trial_run(results, env) as proc:
        _trial_started(proc, results.with_suffix(".log"))
        listening = bound_sockets(("tcp", "tcp6"))
        bound = {}
        for pid in descendants(proc.pid) | {proc.pid}:
            for inode in socket_inodes(pid) & listening.keys():
                bound[inode] = (pid, listening[inode].address)
        _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err[-3000:]
    assert len(bound) >= 3, bound  # GCS, raylet and the worker listen at least
    assert {address for _, address in bound.values()} <= LOOPBACK, bound
