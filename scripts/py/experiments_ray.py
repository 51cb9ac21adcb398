"""The experiment runner's trials on Ray (issue 17): locally by default, on a cluster by one
flag.

Workers are Ray actors (`TrialWorker`), one per CPU of the cluster (or ``--jobs``). Each holds
the PlanningContext of every scene it has planned in, built on its first trial there, as the
old process pool's workers did; trials are actor method calls, handed to whichever worker is
idle, preferring one that already holds the trial's scene.

Why not the issue's "one actor per scene": on two cores four scene actors would either hold
four CPUs that are not there (two would never start) or run four trials at once on two cores;
on a cluster, four actors would use four of its CPUs however many it has. A scene's context
costs seconds to build, a trial seconds to minutes, so building it once per worker costs
little, and the grid scales with the cluster's CPUs.

What stays true whatever happens to a worker or a node: the driver alone writes the results
file (one fsynced line per finished trial, `experiments_lib.append_record`); a trial whose
worker dies (a crash in native code, a killed process, a lost node) is planned once more on
a fresh worker and, if that dies too, recorded as failed with the reason; a worker is given
trials only once it has started, so a replacement that the cluster cannot place holds up no
trial.
"""
from __future__ import annotations

import os
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import ray
from ray.exceptions import ActorDiedError, ActorUnavailableError, RayActorError, WorkerCrashedError

import experiments_lib as lib

#: How often a trial is planned at most when its worker dies (the first try and one retry).
MAX_ATTEMPTS = 2
#: Workers that may fail to start in a row before the run gives up (an import error in the
#: workers' environment fails every start the same way).
MAX_START_FAILURES = 3
#: Errors that mean the worker (its process or its node) died, not the trial's own failure:
#: run_trial never raises, so any of these is the machinery's.
WORKER_LOST = (ActorDiedError, ActorUnavailableError, RayActorError, WorkerCrashedError)
SCRIPTS_PY = Path(__file__).resolve().parent


class WorkersFailedToStart(RuntimeError):
    """MAX_START_FAILURES workers in a row died before their first trial."""


@ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)
class TrialWorker:
    """One worker process: the runner's per-process worker state (experiments_lib), its
    output in the run's log file."""

    def __init__(self, time_limit_s: float | None, log_path: str | None) -> None:
        # One thread per worker: the workers are the parallelism (BLAS threads would
        # oversubscribe the cores).
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
        lib.init_worker(time_limit_s, log_path)

    def where(self) -> dict[str, Any]:
        """This worker's process id and Ray node id (called once it has started)."""
        return {"worker_pid": os.getpid(), "worker_node": ray.get_runtime_context().get_node_id()}

    def run(self, trial: lib.Trial) -> dict[str, Any]:
        # The log says which trial a death cut short, and in which process.
        print(f"trial started: {describe_trial(trial)} (pid {os.getpid()})", flush=True)
        return lib.run_trial(trial)


@dataclass
class WorkerStats:
    """Throughput of one worker over the run."""

    node: str
    trials: int = 0
    busy_s: float = 0.0   # sum of the trials' wall times [s]

    def per_hour(self) -> float:
        return 3600.0 * self.trials / self.busy_s if self.busy_s > 0 else 0.0


@dataclass
class _Worker:
    actor: Any
    ready: Any                        # ObjectRef of where(): resolved once the actor started
    pid: int = 0
    node: str = ""
    scenes: set[str] = field(default_factory=set)


def start_ray(address: str | None, jobs: int | None) -> int:
    """Join the cluster at `address` (or RAY_ADDRESS), or start a local Ray instance with
    `jobs` CPUs (default: this machine's cores). The number of workers to run: `jobs`, or the
    cluster's CPUs."""
    # The actors import this module and experiments_lib by name: scripts/py must be on their
    # path, on every node (each node runs the same checkout at the same path, scripts/setup
    # done: the workers need its ROS and planning libraries).
    path = os.pathsep.join(p for p in (str(SCRIPTS_PY), os.environ.get("PYTHONPATH", "")) if p)
    runtime_env = {"env_vars": {"PYTHONPATH": path}}
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        ray.init(address=address, runtime_env=runtime_env, log_to_driver=False,
                 logging_level="WARNING")
        cpus = int(ray.cluster_resources().get("CPU", 0))
        return max(1, min(jobs, cpus) if jobs else cpus)
    cpus = jobs or os.cpu_count() or 1
    # A local instance listens on loopback only (experiments.import_ray_runner); keep Ray's
    # token check on as well (Ray 2.61's default) whatever the environment says: other users
    # of this machine reach loopback too. The object store carries only the trials' records:
    # 128 MB instead of Ray's 30 % of the machine's memory.
    os.environ["RAY_AUTH_MODE"] = "token"
    ray.init(num_cpus=cpus, include_dashboard=False, runtime_env=runtime_env,
             object_store_memory=128 * 1024 ** 2, log_to_driver=False, logging_level="WARNING")
    return cpus


def cluster_description() -> dict[str, Any]:
    """The cluster the run used, for the results file's header."""
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    return {"ray_version": ray.__version__, "address": ray.get_runtime_context().gcs_address,
            "nodes": len(nodes), "cpus": int(ray.cluster_resources().get("CPU", 0))}


class TrialPool:
    """`workers` TrialWorker actors; `run` yields every trial's record as it finishes."""

    def __init__(self, workers: int, time_limit_s: float | None, log_path: Path) -> None:
        self._args = (time_limit_s, str(log_path))
        self._workers: list[_Worker] = []   # every worker started, dead ones included
        for _ in range(workers):
            self._new_worker()
        self.stats: dict[str, WorkerStats] = {}
        self.retried: list[str] = []   # trials planned again after their worker died

    def _new_worker(self) -> _Worker:
        actor = TrialWorker.remote(*self._args)
        worker = _Worker(actor, actor.where.remote())
        self._workers.append(worker)
        return worker

    def run(self, trials: list[lib.Trial]) -> Iterator[dict[str, Any]]:
        queue: deque[tuple[lib.Trial, int]] = deque((t, 1) for t in trials)
        starting = {w.ready: w for w in self._workers}
        start_failures = 0
        idle: list[_Worker] = []
        running: dict[Any, tuple[_Worker, lib.Trial, int, float]] = {}
        while queue or running:
            for worker in idle[:]:
                if not queue:
                    break
                trial, attempt = self._next_for(worker, queue)
                idle.remove(worker)
                running[worker.actor.run.remote(trial)] = (worker, trial, attempt,
                                                           time.monotonic())
            done, _ = ray.wait([*starting, *running], num_returns=1, timeout=1.0)
            for ref in done:
                if ref in starting:
                    worker = starting.pop(ref)
                    try:
                        where = ray.get(ref)
                    except WORKER_LOST as err:   # died while starting: try another one
                        start_failures += 1
                        if start_failures >= MAX_START_FAILURES:
                            raise WorkersFailedToStart(
                                f"{start_failures} trial workers in a row failed to start; "
                                f"the last: {_first_lines(err)}") from None
                        replacement = self._new_worker()
                        starting[replacement.ready] = replacement
                        continue
                    start_failures = 0
                    worker.pid, worker.node = where["worker_pid"], where["worker_node"]
                    idle.append(worker)
                    continue
                worker, trial, attempt, sent_s = running.pop(ref)
                try:
                    record = ray.get(ref)
                except WORKER_LOST as err:
                    replacement = self._new_worker()
                    starting[replacement.ready] = replacement
                    if attempt < MAX_ATTEMPTS:
                        self.retried.append(describe_trial(trial))
                        queue.appendleft((trial, attempt + 1))
                        continue
                    record = lost_trial_record(trial, err)
                else:
                    idle.append(worker)
                    worker.scenes.add(trial.scene)
                    stats = self.stats.setdefault(f"{worker.pid}@{worker.node[:8]}",
                                                  WorkerStats(worker.node))
                    stats.trials += 1
                    stats.busy_s += float(record.get("wall_time_s") or 0.0)
                record.update(attempts=attempt, worker_node=worker.node,
                              dispatch_time_s=lib._num(time.monotonic() - sent_s))
                yield record

    @staticmethod
    def _next_for(worker: _Worker, queue: deque[tuple[lib.Trial, int]]) -> tuple[lib.Trial, int]:
        """The first queued trial in a scene the worker holds, else the first one."""
        for i, (trial, attempt) in enumerate(queue):
            if trial.scene in worker.scenes:
                del queue[i]
                return trial, attempt
        return queue.popleft()

    def stop(self) -> None:
        """Kill every worker (an interrupted run: a trial's remaining minutes are not
        waited for)."""
        for worker in self._workers:
            try:
                ray.kill(worker.actor)
            except Exception:  # noqa: BLE001 - already gone
                pass


def _first_lines(err: Exception, n: int = 12) -> str:
    """The head of a Ray error (its remote traceback names the cause)."""
    return "\n".join(str(err).splitlines()[:n])


def describe_trial(trial: lib.Trial) -> str:
    return f"{trial.scene} {trial.theta_deg:g} deg {trial.method} seed {trial.seed}"


def lost_trial_record(trial: lib.Trial, err: Exception) -> dict[str, Any]:
    """The record of a trial whose worker died on every attempt."""
    reason = f"its worker died on all {MAX_ATTEMPTS} attempts: {type(err).__name__}: " \
             f"{str(err).splitlines()[0] if str(err) else ''}"
    return {"type": "trial", "scene": trial.scene, "theta_deg": trial.theta_deg,
            "method": trial.method, "seed": trial.seed, "plan_seed": trial.plan_seed,
            "success": False, "internal_error": True, "valid": None,
            "failure": {"stage": "worker", "code": 99, "code_name": "WORKER_DIED",
                        "reason": reason},
            "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def shutdown() -> None:
    """Disconnect from the cluster (a local instance started by `start_ray` stops with it)."""
    if ray.is_initialized():
        ray.shutdown()
