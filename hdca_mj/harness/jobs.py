"""Jobs: the one way the package runs independent computations, here or in parallel.

A job is `fn(arg)`: a module-level function and plain data (file paths, override tables,
learned coefficients as lists), so that it can run in another process; nothing live crosses.
Every job is deterministic and independent of the others, so results do not depend on the
engine or the schedule. Only the main process writes files: a job only computes and returns.

An engine has one interface:

  submit(fn, arg) -> handle     starts the job (or queues it)
  wait(handles) -> [(handle, Outcome)]
                                blocks until at least one of `handles` is done; gives every
                                done one, in the order of `handles`. `Outcome.get()` is the
                                job's value, or raises the exception the job raised
  close()                       waits for the engine's workers to end (after the last wait)
  terminate()                   stops the workers now (an error, Ctrl-C)
  name, capacity                what it is, and how many jobs are worth keeping in flight

The engines: `InlineEngine` (in this process, one job at a time, in submission order, each
when it is waited for), `PoolEngine` (spawned worker processes on this machine, with the
signal handling that lets Ctrl-C, SIGTERM and a full disk end a run within seconds) and
`RayEngine` (a local Ray instance or a cluster; Ray is the optional `sweep` extra, imported
only here). `local_engine(workers)` is the inline engine for one worker, else the pool.
`Dispatcher` runs jobs with a callback each (`on_done(value)`, in this process) on any
engine: the experiments and the stress test use it; the sweep schedules on an engine itself.
"""
from __future__ import annotations

import contextlib
import dataclasses
import logging
import multiprocessing
import multiprocessing.connection
import multiprocessing.queues
import os
import signal
import threading
import time
from typing import Any, Callable, Iterator, Protocol

MAX_RETRIES = 3  # Ray: a job whose worker dies is run again, up to this many times
MISSING_RAY = ("the Ray engine needs the 'sweep' extra (Ray, tqdm): "
               "pip install 'hdca-mujoco[sweep]' (or make install-dev)")


class EngineError(ValueError):
    """An engine that cannot start (one line: what is missing and how to get it)."""


@dataclasses.dataclass
class Outcome:
    """A finished job: its value, or the exception it raised."""

    value: Any = None
    error: BaseException | None = None

    def get(self) -> Any:
        if self.error is not None:
            raise self.error
        return self.value


def _outcome(get: Callable[[], Any]) -> Outcome:
    try:
        return Outcome(get())
    except Exception as e:  # noqa: BLE001 - the job's own error, handed to the caller
        return Outcome(error=e)


class Engine(Protocol):
    name: str
    capacity: int

    def submit(self, fn: Callable[[Any], Any], arg: Any) -> Any: ...

    def wait(self, handles: list) -> list[tuple[Any, Outcome]]: ...

    def close(self) -> None: ...

    def terminate(self) -> None: ...


def worker_count(requested: int, n_jobs: int) -> int:
    """`requested` workers, capped at the number of jobs and of CPUs (at least 1)."""
    return max(1, min(requested, n_jobs, os.cpu_count() or 1))


def local_engine(workers: int) -> "InlineEngine | PoolEngine":
    """The inline engine for one worker (or fewer), else a pool of `workers` processes."""
    return InlineEngine() if workers <= 1 else PoolEngine(workers)


@contextlib.contextmanager
def running(engine: Engine, own: bool = True) -> Iterator[Engine]:
    """Closes an engine one owns when the block ends, or stops its workers first if the
    block raises (an error, Ctrl-C); an engine one does not own is left as it is."""
    try:
        yield engine
    except BaseException:
        if own:
            engine.terminate()
        raise
    if own:
        engine.close()


class Dispatcher:
    """Jobs with a callback each on an engine: `on_done(value)` runs in this process, in
    `drain`, as each job finishes (and may submit more jobs). A job's exception is raised
    from `drain` when its turn comes."""

    def __init__(self, engine: Engine):
        self.engine = engine
        self.pending: dict[Any, Callable[[Any], None] | None] = {}   # submission order

    def submit(self, fn: Callable[[Any], Any], arg: Any,
               on_done: Callable[[Any], None] | None = None) -> Any:
        handle = self.engine.submit(fn, arg)
        self.pending[handle] = on_done
        return handle

    def drain(self) -> None:
        """Waits until every submitted job (and every job an `on_done` submits) is done."""
        while self.pending:
            for handle, outcome in self.engine.wait(list(self.pending)):
                on_done = self.pending.pop(handle)
                value = outcome.get()
                if on_done:
                    on_done(value)


# ---------------------------------------------------------------------------- inline
class InlineEngine:
    """Runs the jobs in this process, one at a time, in submission order: a job runs when
    it is the first of the handles waited for."""

    name = "inline"
    capacity = 1

    def __init__(self):
        self._jobs: dict[int, tuple[Callable, Any]] = {}
        self._n = 0

    def submit(self, fn: Callable[[Any], Any], arg: Any) -> int:
        self._n += 1
        self._jobs[self._n] = (fn, arg)
        return self._n

    def wait(self, handles: list) -> list[tuple[Any, Outcome]]:
        h = handles[0]
        fn, arg = self._jobs.pop(h)
        return [(h, _outcome(lambda: fn(arg)))]

    def close(self) -> None:
        pass

    def terminate(self) -> None:
        self._jobs.clear()


# ------------------------------------------------------------------------------ pool
# The pool's queue operations: a worker in one of them may hold the queue's lock.
_GET_CODE = multiprocessing.queues.SimpleQueue.get.__code__
_PUT_CODE = multiprocessing.queues.SimpleQueue.put.__code__
# The pipe's reads and writes under those locks.
_CONNECTION_FILE = multiprocessing.connection.__file__
# A worker handing back a result when SIGTERM comes looks again this much later (s), and
# gives up on the result after HAND_BACK_LIMIT_S: a write that long is one nobody reads
# (the pool's result reader has ended), and would otherwise keep the worker forever.
HAND_BACK_RECHECK_S = 0.02
HAND_BACK_LIMIT_S = 2.0


def _queue_operation(frame) -> str | None:
    """"get" or "put" when `frame` is in the pool queue's get or put, at most inside the
    pipe's read or write (where the queue's lock may be held); else None (a run, a task
    being unpickled, a result being pickled: no lock held, nothing half-written)."""
    inner = []
    while frame is not None:
        if frame.f_code in (_GET_CODE, _PUT_CODE):
            if all(f.f_code.co_filename == _CONNECTION_FILE for f in inner):
                return "get" if frame.f_code is _GET_CODE else "put"
            return None
        inner.append(frame)
        frame = frame.f_back
    return None


def worker_exit(signum, frame, deadline: float | None = None):
    """SIGTERM in a worker. Waiting for a task (in the task queue's get, its pipe's read)
    it raises SystemExit, whose unwinding releases the queue's lock: a worker gone with the
    lock held would leave the pool's terminate waiting for it forever. Handing back a result
    (the result queue's put, its pipe's write) it finishes first: a message cut off half-way
    would leave the pool's result reader waiting forever for the rest, since the main
    process holds the pipe's writing end too; it looks again every HAND_BACK_RECHECK_S
    (SIGALRM) and exits once out of the put, or after HAND_BACK_LIMIT_S (`deadline`): a
    write still blocked then has no reader left. Anywhere else it exits at once: an exception
    raised inside a run could be swallowed where the run's code calls back from C (numba's
    compiled-code cache does, through ctypes), leaving the worker alive with SIGTERM
    ignored; and one raised while a task is unpickled (after the queue's lock is released;
    the unpickling imports modules) would come out as another exception, a traceback on
    the terminal."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    where = _queue_operation(frame)
    if where == "put":
        if deadline is None:
            deadline = time.monotonic() + HAND_BACK_LIMIT_S
        if time.monotonic() < deadline:
            signal.signal(signal.SIGALRM, lambda _s, f: worker_exit(signum, f, deadline))
            signal.setitimer(signal.ITIMER_REAL, HAND_BACK_RECHECK_S)
            return
    if where == "get":
        raise SystemExit(128 + signum)
    os._exit(128 + signum)


def worker_init(parent: int | None = None) -> None:
    """Workers leave interrupts to the main process: SIGINT (Ctrl-C reaches the whole
    process group) is ignored; SIGTERM (the pool's terminate, or a signal to the group)
    ends them quietly (`worker_exit`). A worker killed outright while idle would leave the
    pool's task-queue lock held, and the pool's terminate would then wait for it forever.

    The main process's death ends them too (`watch_parent`): a main process killed outright
    (`kill -9`) leaves no worker finishing its run, then failing to hand it back with a
    BrokenPipeError."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, worker_exit)
    if parent is not None:
        watch_parent(parent)


# How often a worker without PR_SET_PDEATHSIG (not Linux) checks that its parent lives (s).
PARENT_POLL_S = 1.0


def watch_parent(parent: int) -> None:
    """Ends this worker at once, silently, when the process `parent` ends: on Linux the
    kernel sends it SIGKILL at the parent's death (prctl PR_SET_PDEATHSIG); elsewhere a
    daemon thread polls the parent pid and exits. No lock needs releasing then (every worker
    of the pool ends, and nobody waits for them), and a worker ended mid-import by a
    catchable signal would print the import's traceback. A parent already gone ends the
    worker at once."""
    if _set_parent_death_signal(signal.SIGKILL):
        if os.getppid() != parent:         # died before the prctl took effect
            os._exit(128 + signal.SIGKILL)
        return
    import threading

    def poll():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(128 + signal.SIGKILL)
    threading.Thread(target=poll, name="watch-parent", daemon=True).start()


def _set_parent_death_signal(signum: int) -> bool:
    """prctl(PR_SET_PDEATHSIG, signum) through libc (Linux); False where it is not there."""
    import sys
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(1, int(signum), 0, 0, 0) == 0      # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return False


class PoolEngine:
    """Runs the jobs on a pool of `workers` spawned worker processes on this machine."""

    name = "pool"

    def __init__(self, workers: int):
        self.workers = workers
        self.capacity = 2 * workers
        # Started with SIGINT ignored, which a new interpreter keeps: a Ctrl-C while a
        # worker is still starting up (before `worker_init`) leaves no traceback.
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            self.pool = multiprocessing.get_context("spawn").Pool(workers, worker_init,
                                                                  (os.getpid(),))
        finally:
            signal.signal(signal.SIGINT, previous)

    def submit(self, fn: Callable[[Any], Any], arg: Any):
        return self.pool.apply_async(fn, (arg,))

    def wait(self, handles: list) -> list[tuple[Any, Outcome]]:
        while True:
            ready = [h for h in handles if h.ready()]
            if ready:
                return [(h, _outcome(h.get)) for h in ready]
            time.sleep(0.02)

    def close(self) -> None:
        self.pool.close()
        self.pool.join()

    def terminate(self) -> None:
        self.pool.terminate()
        self.pool.join()


# ------------------------------------------------------------------------------- ray
class RayEngine:
    """Runs the jobs on Ray: a cluster at `address` (or RAY_ADDRESS), else a local instance
    with `workers` CPUs that starts here and stops on `close`. A job whose worker dies is
    retried (MAX_RETRIES); an exception raised by a job is not (it would raise again)."""

    name = "ray"

    def __init__(self, workers: int = 2, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise EngineError(MISSING_RAY) from None
        self.ray = ray
        address = address or os.environ.get("RAY_ADDRESS") or None
        env = {"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}}
        kwargs = dict(include_dashboard=False, log_to_driver=False,
                      logging_level=logging.WARNING, runtime_env=env)
        t0 = time.perf_counter()
        # ray.init installs its own SIGTERM handlers (Python: sys.exit; C++: a stack dump):
        # the command's own handler is put back, so SIGTERM still ends it with 143.
        main_thread = threading.current_thread() is threading.main_thread()
        handler = signal.getsignal(signal.SIGTERM) if main_thread else None
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=workers, **kwargs)
        if handler is not None:
            signal.signal(signal.SIGTERM, handler)
        self.start_s = time.perf_counter() - t0
        self.address = address
        self.cpus = int(ray.cluster_resources().get("CPU", workers))
        self.capacity = max(2, 2 * self.cpus)
        self._remote: dict = {}

    def submit(self, fn: Callable[[Any], Any], arg: Any):
        if fn not in self._remote:
            self._remote[fn] = self.ray.remote(max_retries=MAX_RETRIES, num_cpus=1)(fn)
        return self._remote[fn].remote(arg)

    def wait(self, handles: list) -> list[tuple[Any, Outcome]]:
        self.ray.wait(handles, num_returns=1)  # blocks until one is done
        ready, _ = self.ray.wait(handles, num_returns=len(handles), timeout=0)
        return [(h, _outcome(lambda h=h: self.ray.get(h))) for h in ready]

    def close(self) -> None:
        self.ray.shutdown()

    def terminate(self) -> None:
        self.ray.shutdown()
