"""Where many runs execute: this process, a local process pool (the default) or Ray.

``animat reproduce`` and ``animat sweep`` hand their runs to an :class:`Executor`:

- ``local``: a pool of ``jobs`` spawned worker processes on this machine (``jobs`` 1: the
  runs execute one after the other in this process). Needs nothing beyond animat.
- ``ray``: Ray actors, one per worker (``pip install -e ".[ray]"``). With an ``address``
  (or ``RAY_ADDRESS`` in the environment) it joins that cluster and uses all its CPUs (or
  ``jobs``); otherwise it starts a local Ray on this machine's cores (or ``jobs``).

Every run is a deterministic function of its task (preset, settings, seed), so whichever
executor runs it, and whichever worker, it gives the same ``episode.csv``.

Compiled kernels: every worker warms up once, when it starts and before the fan-out
(:func:`warm_up`: numba compiles or loads the classifier systems' kernels, MuJoCo builds
a world), so no task pays for it; numba's on-disk cache goes to one folder per node
(numba's own, or the folder :data:`NUMBA_CACHE_ENV` names), shared by that node's workers.

Progress: a task can report the cycles it has done (:func:`heartbeat_hooks`, episode hooks);
the executor gathers the reports and calls ``on_heartbeat`` with what is running, every
``heartbeat_s`` seconds.
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
import queue as queue_mod
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

from animat.episode import CycleRecord, EpisodeInfo, Hook

EXECUTORS = ("local", "ray")
#: Environment variable naming the folder of numba's on-disk cache on each node.
NUMBA_CACHE_ENV = "ANIMAT_NUMBA_CACHE"
#: Seconds between two progress reports of a running task.
REPORT_EVERY_S = 2.0

#: Ray settings (environment variables its processes read at start) for a Ray started
#: here, set only around ``ray.init``; a value already in the environment wins, and a
#: cluster keeps its own. ``RAY_worker_niceness`` 0 (Ray's default is 15): the workers are
#: the job, and at 15 they yield the CPU to Ray's own daemons (dashboard, agents,
#: monitors), which start up alongside the workers' warm-up.
LOCAL_RAY_ENV = {"RAY_worker_niceness": "0"}

#: Progress: ``{task index: (label, cycles done, cycles in all)}`` for the running tasks.
Running = dict[int, tuple[str, int, int]]


@dataclass(frozen=True)
class Task:
    """One run: ``fn(*args)`` in a worker; ``label`` names it in progress lines."""

    fn: Callable[..., Any]
    args: tuple[Any, ...]
    label: str


def numba_cache_dir() -> str | None:
    """The folder for numba's cache on every node (``ANIMAT_NUMBA_CACHE``); None: numba's
    own, which is per node already (``__pycache__`` beside the installed controllers, or the
    user's cache folder where that is read-only), the one ``animat run`` uses too."""
    return os.environ.get(NUMBA_CACHE_ENV) or None


def warm_up() -> float:
    """Load everything a run needs once per worker: the classifier systems' compiled kernels
    of both learner kinds and a MuJoCo world. Returns the seconds it took."""
    t0 = time.perf_counter()
    from robot.sim import SimRobot
    from sim2real.onboard import warm_up as warm_learners

    warm_learners()
    from animat.runner import resolve_config

    with SimRobot(resolve_config("light-circle"), seed=0) as sim:
        sim.step(0)
    return time.perf_counter() - t0


# --- the worker side: what a running task reports ---------------------------------------

_sink: Callable[[int, str, int, int], None] | None = None  # set in a worker (or in-process)
_current: tuple[int, str] | None = None  # the task this worker runs now


def _set_task(index: int | None, label: str = "") -> None:
    global _current
    _current = None if index is None else (index, label)


class _Heartbeat(Hook):
    """Reports the cycles done of the task this worker runs, at most every
    :data:`REPORT_EVERY_S` seconds. A run's every loop reports (two-phase training's phase
    1, one per module, then the run's own): the label says which."""

    def __init__(self):
        self.next = 0.0
        self.phase = ""
        self.total = 0

    def on_start(self, info: EpisodeInfo) -> None:
        _, _, phase = info.name.partition(" phase ")
        self.phase = f" (phase {phase})" if phase else ""
        self.total = info.cycles
        self.next = 0.0

    def on_cycle(self, record: CycleRecord) -> None:
        if record.index & 63:
            return
        now = time.monotonic()
        if now >= self.next:
            self.next = now + REPORT_EVERY_S
            if _sink is not None and _current is not None:
                with contextlib.suppress(Exception):  # progress never stops a run
                    label = _current[1] + self.phase
                    _sink(_current[0], label, record.index + 1, self.total)


def heartbeat_hooks() -> list[Hook]:
    """The episode hook that reports progress to the executor running this task (none when
    nothing listens); give it to ``run_episode(monitors=...)``."""
    return [_Heartbeat()] if _sink is not None and _current is not None else []


def _call(index: int, task: Task) -> tuple[int, Any]:
    _set_task(index, task.label)
    try:
        return index, task.fn(*task.args)
    finally:
        _set_task(None)


def _local_worker_init(reports, cache_dir: str | None) -> None:
    """A local pool worker: its numba cache, its progress sink, then the warm-up."""
    global _sink
    # a Ctrl-C is the parent's to handle: it stops the workers itself (SIGTERM)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if cache_dir:
        os.environ["NUMBA_CACHE_DIR"] = cache_dir
    reports.put_nowait(("pid", os.getpid()))

    def sink(index, label, done, total):
        reports.put_nowait((index, label, done, total))

    _sink = sink
    warm_up()


# --- the driver side --------------------------------------------------------------------


class Executor:
    """Runs tasks, gives their results as they finish and reports progress.

    Args:
        jobs: workers (default: this machine's cores; with Ray joining a cluster: its CPUs).
        heartbeat_s: seconds between two ``on_heartbeat`` calls while tasks run (0: none).
        on_heartbeat: told ``(running, finished, elapsed_s)``.
    """

    name = "executor"

    def __init__(
        self,
        jobs: int | None = None,
        heartbeat_s: float = 30.0,
        on_heartbeat: Callable[[Running, int, float], None] | None = None,
    ):
        if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
            raise ValueError(f"--jobs takes a whole number >= 1, got {jobs!r}")
        if (isinstance(heartbeat_s, bool) or not isinstance(heartbeat_s, int | float)
                or not math.isfinite(heartbeat_s) or heartbeat_s < 0):  # fmt: skip
            raise ValueError(f"--heartbeat takes seconds >= 0, got {heartbeat_s!r}")
        self.jobs = jobs
        self.heartbeat_s = float(heartbeat_s)
        self.on_heartbeat = on_heartbeat
        self.running: Running = {}
        self.finished = 0
        self._done: set[int] = set()
        self._t0 = time.perf_counter()
        self._next_beat = 0.0

    @property
    def workers(self) -> int:
        """The number of workers the tasks run on."""
        return self.jobs or os.cpu_count() or 1

    def describe(self) -> str:
        """A few words for the start line, e.g. ``2 local worker(s)``."""
        return f"{self.workers} {self.name} worker(s)"

    def map(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        """Run ``tasks``; yields ``(index, result)`` as each finishes. An error in a task is
        raised here (the other tasks are cancelled)."""
        self._t0 = time.perf_counter()
        self._next_beat = self._t0 + self.heartbeat_s
        self.running, self.finished, self._done = {}, 0, set()
        for index, result in self._map(list(tasks)):
            self._done.add(index)
            self.running.pop(index, None)
            self.finished += 1
            yield index, result

    def _map(self, tasks: list[Task]) -> Iterator[tuple[int, Any]]:
        raise NotImplementedError

    def _note(self, index: int, label: str, done: int, total: int) -> None:
        if index not in self._done:  # a late report of a finished task is dropped
            self.running[index] = (label, done, total)

    def _beat(self) -> None:
        """Call ``on_heartbeat`` when it is due."""
        if not self.heartbeat_s or self.on_heartbeat is None:
            return
        now = time.perf_counter()
        if now >= self._next_beat:
            self._next_beat = now + self.heartbeat_s
            self.on_heartbeat(dict(self.running), self.finished, now - self._t0)

    def close(self) -> None:
        """Release the workers (a Ray started here is shut down)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LocalExecutor(Executor):
    """A pool of spawned worker processes on this machine; ``jobs`` 1: this process."""

    name = "local"

    def _map(self, tasks: list[Task]) -> Iterator[tuple[int, Any]]:
        if self.workers <= 1 or len(tasks) <= 1:
            yield from self._serial(tasks)
            return
        ctx = get_context("spawn")
        reports = ctx.Queue()
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(tasks)),
            mp_context=ctx,
            initializer=_local_worker_init,
            initargs=(reports, numba_cache_dir()),
        )
        self._pids: set[int] = set()
        futs: dict[Any, int] = {}
        ok = False
        try:
            futs = {pool.submit(_call, i, t): i for i, t in enumerate(tasks)}
            pending = set(futs)
            while pending:
                done = {f for f in pending if f.done()}
                if not done:
                    self._drain(reports, timeout=0.2)
                    self._beat()
                    continue
                for fut in as_completed(done):
                    pending.discard(fut)
                    self._drain(reports, timeout=0)
                    yield fut.result()
            ok = True
        finally:
            for fut in futs:
                fut.cancel()
            if not ok:  # an error, an interrupt or a closed generator: the runs stop now
                self._drain(reports, timeout=0)
                for pid in self._pids:
                    with contextlib.suppress(OSError):
                        os.kill(pid, signal.SIGTERM)
            pool.shutdown(wait=True, cancel_futures=True)
            reports.close()
            reports.join_thread()

    def _drain(self, reports, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
            try:
                left = deadline - time.monotonic()
                item = reports.get(timeout=left) if left > 0 else reports.get_nowait()
            except (queue_mod.Empty, OSError, ValueError, EOFError):
                return
            if item[0] == "pid":
                self._pids.add(item[1])
            else:
                self._note(*item)
            timeout = 0

    def _serial(self, tasks: list[Task]) -> Iterator[tuple[int, Any]]:
        global _sink
        before = _sink

        def sink(index, label, done, total):
            self._note(index, label, done, total)
            self._beat()

        _sink = sink
        try:
            for i, task in enumerate(tasks):
                self._note(i, task.label, 0, 0)
                yield _call(i, task)
        finally:
            _sink = before


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ValueError(
            '--executor ray needs Ray: pip install -e ".[ray]" (or use --executor local)'
        ) from None
    return ray


def _no_api_server(self, **kw) -> None:
    """Stands in for ``ray._private.node.Node.start_api_server`` (see _lean_local_start)."""


@contextlib.contextmanager
def _lean_local_start(ray, enabled: bool = True):
    """Around ``ray.init`` for a local Ray that this process starts (never for a cluster):
    two trims to Ray's own start-up, each left out where this Ray lacks what it changes.

    - No API server: with ``include_dashboard=False`` Ray still starts a dashboard
      process for its job and state APIs (``ray job``, ``ray list``), which the executor
      never calls; ``ray.init`` waited about half a second for it, and its start took the
      CPU from the workers' warm-up.
    - No autoscaler monitor (``ray start --no-monitor``; ``ray.init`` has no such
      argument): a one-machine Ray of fixed size has nothing to scale, and the monitor, a
      Python process, costs about a second at every shutdown (which the command waits for
      before it exits).

    Each replaces an attribute of ``ray._private`` for the duration of the call; all are put
    back afterwards.
    """
    try:
        from ray._private import parameter
    except ImportError:  # another Ray: start it as it is
        enabled = False
    patches = []
    if enabled and hasattr(parameter, "RayParams"):
        base_params = parameter.RayParams

        class _Params(base_params):
            def __init__(self, *args, **kw):
                super().__init__(*args, **kw)
                if hasattr(self, "no_monitor"):
                    self.no_monitor = True

        patches = [(parameter, "RayParams", _Params)]
        with contextlib.suppress(ImportError):
            from ray._private.node import Node

            if hasattr(Node, "start_api_server"):
                patches.append((Node, "start_api_server", _no_api_server))
    saved = [(module, name, getattr(module, name)) for module, name, _ in patches]
    for module, name, value in patches:
        setattr(module, name, value)
    try:
        yield
    finally:
        for module, name, value in saved:
            setattr(module, name, value)


class RayExecutor(Executor):
    """Ray actors, one per worker, each warmed up once; tasks go to whichever is free.

    Args:
        address: a Ray cluster to join (``ray://HOST:10001`` or ``HOST:6379``); default
            ``RAY_ADDRESS`` from the environment, else a local Ray started on this machine.
        jobs: actors (default: the cluster's CPUs, or this machine's cores for a local Ray).
    """

    name = "ray"

    def __init__(self, jobs: int | None = None, address: str | None = None, **kw):
        super().__init__(jobs, **kw)
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self._ray = None
        self._started = False
        self._actors: list[Any] = []

    def _connect(self):
        if self._ray is not None:
            return self._ray
        ray = _import_ray()
        env: dict[str, Any] = {"env_vars": {}}
        if numba_cache_dir():
            env["env_vars"]["NUMBA_CACHE_DIR"] = numba_cache_dir()
        if "ANIMAT_NO_NUMBA" in os.environ:
            env["env_vars"]["ANIMAT_NO_NUMBA"] = os.environ["ANIMAT_NO_NUMBA"]
        wait_for_ray_shutdown()
        if not ray.is_initialized():
            kw: dict[str, Any] = {
                "runtime_env": env,
                "include_dashboard": False,
                "log_to_driver": True,
                "configure_logging": False,
            }
            if self.address:
                kw["address"] = self.address
            else:  # a new local Ray, never one that happens to run here already
                kw["address"] = "local"
                kw["num_cpus"] = self.jobs or os.cpu_count() or 1
            # read by the processes ray.init starts; then the environment is ours again
            ours = {} if self.address else {
                k: v for k, v in LOCAL_RAY_ENV.items() if k not in os.environ}  # fmt: skip
            os.environ.update(ours)
            try:
                with _lean_local_start(ray, enabled=not self.address):
                    ray.init(**kw)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = self.address or "a local Ray"
                raise ValueError(f"cannot start or join {where}: {exc}") from None
            finally:
                for k in ours:
                    os.environ.pop(k, None)
            self._started = True
        self._ray = ray
        return ray

    @property
    def workers(self) -> int:
        if self.jobs:
            return self.jobs
        if self._ray is None:
            return os.cpu_count() or 1
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def describe(self) -> str:
        self._connect()
        where = f"cluster {self.address}" if self.address else "a local Ray"
        return f"{self.workers} ray worker(s) on {where}"

    def _map(self, tasks: list[Task]) -> Iterator[tuple[int, Any]]:
        ray = self._connect()
        free_cpus = int(ray.available_resources().get("CPU", 0))
        if free_cpus < 1:
            raise ValueError(
                "the Ray cluster has no free CPU for a worker (another job holds them all)"
            )
        n = min(self.workers, len(tasks), free_cpus)
        # two threads per actor: one runs the tasks, one answers ``progress`` meanwhile
        actor_cls = ray.remote(num_cpus=1, max_concurrency=2)(_RayWorker)
        self._actors = []
        todo = list(enumerate(tasks))[::-1]
        busy: dict[Any, Any] = {}
        warming: dict[Any, Any] = {}
        free: list[Any] = []
        try:
            self._actors = [actor_cls.remote() for _ in range(n)]
            warming.update((a.ready.remote(), a) for a in self._actors)
            while warming:  # each warms up once, before its first task
                ready, _ = ray.wait(list(warming), num_returns=1, timeout=0.5)
                for ref in ready:
                    self._get(ray, ref)
                    free.append(warming.pop(ref))
                self._beat()
            while todo or busy:
                while free and todo:
                    actor = free.pop()
                    i, task = todo.pop()
                    busy[actor.run.remote(i, task)] = actor
                ready, _ = ray.wait(list(busy), num_returns=1, timeout=0.5)
                for ref in ready:
                    free.append(busy.pop(ref))
                    yield self._get(ray, ref)
                due = time.perf_counter() >= self._next_beat
                if due and self.heartbeat_s and self.on_heartbeat is not None:
                    self.running = {}
                    for snapshot in ray.get([a.progress.remote() for a in busy.values()]):
                        for index, item in snapshot.items():
                            self._note(index, *item)
                self._beat()
        finally:
            for actor in self._actors:  # the runs still going stop with their actors
                with contextlib.suppress(Exception):
                    ray.kill(actor)
            # No Ray object outlives the map, even in a traceback that holds this frame:
            # one released after the background shutdown has begun ends the process.
            self._actors = []
            busy.clear()
            warming.clear()
            free.clear()

    @staticmethod
    def _get(ray, ref):
        """``ray.get``, raising a task's own error (not Ray's wrapper around it)."""
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as exc:
            cause = getattr(exc, "cause", None)
            if isinstance(cause, BaseException):
                raise cause from None
            raise

    def close(self) -> None:
        """Release the actors; a Ray started here shuts down in the background (about a
        second of stopping its processes, while the caller writes its report), and
        :func:`wait_for_ray_shutdown` waits for it (as the next Ray executor and the
        interpreter's exit do)."""
        if self._ray is not None and self._started:
            global _shutdown
            ray = self._ray

            def stop():
                with contextlib.suppress(Exception):
                    ray.shutdown()

            wait_for_ray_shutdown()
            gc.collect()  # Ray objects in cycles go now, before Ray does (see _map)
            _shutdown = threading.Thread(target=stop, name="ray-shutdown")  # not a daemon:
            _shutdown.start()  # the interpreter waits for it before it exits
        self._ray, self._started = None, False


_shutdown: threading.Thread | None = None  # a local Ray shutting down in the background


def wait_for_ray_shutdown(timeout: float | None = None) -> None:
    """Wait until a local Ray that a :class:`RayExecutor` started has shut down."""
    global _shutdown
    if _shutdown is not None:
        _shutdown.join(timeout)
        if not _shutdown.is_alive():
            _shutdown = None


class _RayWorker:
    """A Ray actor that warms up once and then runs task after task; a second thread
    answers ``progress`` (the latest report of the task it runs) while a task runs."""

    def __init__(self):
        global _sink
        self.latest: Running = {}

        def sink(index, label, done, total):
            self.latest = {index: (label, done, total)}

        _sink = sink
        self.warm_s = warm_up()

    def ready(self) -> float:
        return self.warm_s

    def progress(self) -> Running:
        return dict(self.latest)

    def run(self, index: int, task: Task) -> tuple[int, Any]:
        self.latest = {index: (task.label, 0, 0)}
        try:
            return _call(index, task)
        finally:
            self.latest = {}


def make_executor(
    name: str = "local",
    jobs: int | None = None,
    address: str | None = None,
    heartbeat_s: float = 30.0,
    on_heartbeat: Callable[[Running, int, float], None] | None = None,
) -> Executor:
    """The executor ``name`` (:data:`EXECUTORS`); ``address`` is Ray's only."""
    if name not in EXECUTORS:
        raise ValueError(f"--executor takes {' or '.join(EXECUTORS)}, got {name!r}")
    if address and name != "ray":
        raise ValueError("--address is the Ray cluster to join: add --executor ray")
    kw = dict(heartbeat_s=heartbeat_s, on_heartbeat=on_heartbeat)
    if name == "ray":
        _import_ray()  # a clear error before anything runs
        return RayExecutor(jobs, address, **kw)
    return LocalExecutor(jobs, **kw)


def run_logged(
    tasks: Sequence[Task],
    start: Callable[[Executor], str],
    *,
    executor: str = "local",
    jobs: int | None = None,
    address: str | None = None,
    heartbeat_s: float = 30.0,
    log: Any = None,
    meta: dict[str, Any] | None = None,
) -> Iterator[tuple[int, int, Any, float]]:
    """Run ``tasks`` on the executor ``executor``, saying on ``log`` (a text stream, or
    None) the start line ``start(executor)`` and the heartbeats; yields ``(k, index,
    result, elapsed_s)`` as each finishes (``k``: how many have). ``meta`` (when given)
    gets the number of ``workers``."""
    t0 = time.perf_counter()

    def say(text: str) -> None:
        if log is not None:
            log.write(text + "\n")
            log.flush()

    def beat(running, finished, _elapsed):
        say(heartbeat_line(running, finished, len(tasks), time.perf_counter() - t0))

    with make_executor(executor, jobs, address, heartbeat_s, beat) as ex:
        say(start(ex))
        if meta is not None:
            meta["workers"] = ex.workers
        for k, (i, r) in enumerate(ex.map(tasks), 1):
            yield k, i, r, time.perf_counter() - t0


def heartbeat_line(running: Running, finished: int, total: int, elapsed: float) -> str:
    """``... 2 running (two-lights-vectorial seed 1000 24,000/60,000 cycles, ...); 3/20
    finished; 95 s elapsed``."""
    parts = []
    for _, (label, done, cycles) in sorted(running.items()):
        parts.append(f"{label} {done:,}/{cycles:,} cycles" if cycles else f"{label} starting")
    if not parts:
        what = "workers starting (each loads the kernels once)" if not finished else "waiting"
        return f"... {what}; {finished}/{total} finished; {elapsed:.0f} s elapsed"
    return (
        f"... {len(running)} running ({', '.join(parts)}); {finished}/{total} finished; "
        f"{elapsed:.0f} s elapsed"
    )
