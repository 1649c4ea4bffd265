"""One worker pool for data collection, Table 1's trainings and Table 2's evaluation.

    for result in run_tasks(function, tasks, workers=4, initializer=setup, initargs=(1,),
                            progress=on_report):
        ...  # results arrive in completion order

- Workers are *spawned* processes: nothing of the parent's VTK/OpenGL, Drake, OpenMP or torch
  state is forked into them. They are not daemons, so a task may start its own processes (a
  torch DataLoader's workers).
- With one worker, or one task at most, the tasks run in this process, through the same steps
  (fresh per-process state, initializer, progress): a result depends only on its task, so the
  results are the same for any number of workers.
- Per-process state: `worker_state(owner)` is a dict that lives as long as the run in this
  process (a worker's lifetime, or one in-process run): where a caller keeps what it builds once
  per process and reuses across tasks (a station, a loaded model).
- Workers call `exit_if_orphaned()` between items of long tasks: a worker whose parent was
  killed stops instead of computing (and writing) for nobody.
- Progress: a task calls `report(item)`; the parent hands each item to `progress(item)`, in
  its own thread (from a queue in pool runs, directly in-process).
- backend="ray" (or a `Backend("ray", address)`) runs the same tasks on Ray: on the cluster at
  `address` (else $RAY_ADDRESS), or, with neither, on a private local Ray of `workers` CPUs. The
  initializer runs once per Ray worker process and run; the reports come back with each task's
  result. A task whose worker process or node died is retried by Ray (RAY_TASK_RETRIES); an
  error raised by a task is not (it would fail again). `retried(index, attempts)` hears of every
  task that took more than one attempt. Tasks must not write into the caller's folders: a node of
  a cluster has its own disk, so a task returns what it made and the caller writes it.

This module imports nothing of pydrake, torch or the rest of drake_grasp: the pydrake-free
training package uses it.
"""

import dataclasses as dc
import functools
import multiprocessing as mp
import os
import queue
import signal
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

BACKENDS = ("local", "ray")
_POLL_S = 0.2  # how often the parent forwards progress reports while it waits for results
# Attempts Ray makes again of a task whose worker process or node died (Ray's own default, said
# here because the collection's and evaluation's fault handling rests on it).
RAY_TASK_RETRIES = 3
# Fault injection for tests: with DRAKE_GRASP_CRASH_ONCE=DIR in a Ray worker's environment, the
# first task attempt of the run to report progress claims DIR/crashed and kills its own worker
# process with SIGKILL, half-way through its work, as a node failure would; Ray's retry then runs
# it again. tests/test_ray_cluster.py uses it; nothing else reads the variable.
CRASH_ONCE = "DRAKE_GRASP_CRASH_ONCE"


@dc.dataclass(frozen=True)
class Backend:
    """Where run_tasks runs the tasks: "local" (this machine's processes) or "ray"; `address`:
    the Ray cluster to join (`ray start --head` printed it; default $RAY_ADDRESS), none for a
    private local Ray."""

    name: str = "local"
    address: str | None = None

    def __post_init__(self):
        if self.name not in BACKENDS:
            raise ValueError(f"unknown backend {self.name!r}; expected {' or '.join(BACKENDS)}")
        if self.address and self.name != "ray":
            raise ValueError(f"--ray-address {self.address} needs --backend ray")

    @classmethod
    def of(cls, backend) -> "Backend":
        """A Backend from a Backend or a name ("local", "ray")."""
        return backend if isinstance(backend, Backend) else cls(backend)

    def describe(self) -> str:
        if self.name == "local":
            return "local processes"
        address = self.address or os.environ.get("RAY_ADDRESS")
        return f"the Ray cluster at {address}" if address else "a local Ray"


LOCAL = Backend()  # the default: this machine's processes


class _Process:
    """What this process knows of the run it works for (one per process, `_this`)."""

    def __init__(self):
        self.function = None  # the run's task function
        self.report = None  # where report(item) goes: a queue's put, the progress callback, a list
        self.parent = None  # the parent's pid in a pool worker; None in-process and on Ray
        self.run = None  # the Ray run this process was set up for
        self.states = {}

    def start(self, function, initializer, initargs, report, parent, run=None):
        self.function, self.report, self.parent, self.run = function, report, parent, run
        self.states = {}
        if initializer is not None:
            initializer(*initargs)


_this = _Process()


def worker_state(owner: str) -> dict:
    """This process's state for `owner` (e.g. "collection"): empty at the start of each run."""
    return _this.states.setdefault(owner, {})


def report(item) -> None:
    """Sends one progress item to the run's `progress` callback (nothing when it has none)."""
    if _this.report is not None:
        _this.report(item)


def parent_alive() -> bool:
    """False in a pool worker whose parent process has died (always True in-process)."""
    return _this.parent is None or os.getppid() == _this.parent


def exit_if_orphaned() -> None:
    """Ends this worker at once if its parent died: between items, so nothing half-done is kept."""
    if not parent_alive():
        os._exit(1)


def _start_worker(function, initializer, initargs, channel, parent):
    _this.start(function, initializer, initargs, channel.put if channel is not None else None, parent)


def _call(index: int, task):
    try:
        return _this.function(task)
    except Exception as error:
        error.add_note(f"in {_name(_this.function)}(tasks[{index}]), process {os.getpid()}")
        raise


def _unwrapped(function):
    while isinstance(function, functools.partial):
        function = function.func
    return function


def _name(function) -> str:
    function = _unwrapped(function)
    return getattr(function, "__qualname__", repr(function))


def run_tasks(function, tasks, *, workers: int, initializer=None, initargs=(), progress=None,
              backend="local", retried=None, ray_resources=None):
    """Yields `function(task)` for every task, in completion order, from `workers` processes.

    function, initializer and initargs must pickle (module-level functions) unless the tasks run
    in this process. `initializer(*initargs)` runs once in each worker before its first task. An
    exception in a task is raised here, noted with the task's index (and, from a worker, with
    the worker's traceback as its cause); the other workers are stopped. `backend`: a name or a
    Backend; on a Ray cluster (an address) its CPUs, not `workers`, bound how many run at once.
    `retried(index, attempts)`: called for each task that took more than one attempt (Ray only).
    `ray_resources`: the options each task gets from Ray, its resources first (default one CPU;
    a training run asks for GPUs, a node of its own where one is free: training/remote.py).
    """
    backend = Backend.of(backend)
    if workers < 1:
        raise ValueError(f"workers must be positive, got {workers}")
    tasks = list(tasks)
    setup = (function, initializer, initargs)
    if backend.name == "ray":
        return _on_ray(tasks, workers, setup, progress, backend.address, retried, ray_resources or {"num_cpus": 1})
    if workers == 1 or len(tasks) <= 1:
        return _in_this_process(tasks, setup, progress)
    return _in_processes(tasks, min(workers, len(tasks)), setup, progress)


def _in_this_process(tasks, setup, progress):
    _this.start(*setup, progress, None)
    try:
        for index, task in enumerate(tasks):
            yield _call(index, task)
    finally:
        _this.start(None, None, (), None, None)  # let go of what the run built


def _in_processes(tasks, workers, setup, progress):
    context = mp.get_context("spawn")  # no forked VTK/OpenGL, Drake or OpenMP state in the workers
    channel = context.Queue() if progress is not None else None
    executor = ProcessPoolExecutor(workers, mp_context=context, initializer=_start_worker,
                                   initargs=(*setup, channel, os.getpid()))
    finished = False
    try:
        pending = {executor.submit(_call, index, task) for index, task in enumerate(tasks)}
        while pending:
            done, pending = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
            _forward(channel, progress)
            for future in done:
                yield future.result()
        executor.shutdown(wait=True)  # the workers exit, flushing their last reports
        finished = True
        _forward(channel, progress)
    finally:
        if not finished:
            _stop(executor)


def _forward(channel, progress):
    while channel is not None:
        try:
            item = channel.get_nowait()
        except queue.Empty:
            return
        progress(item)


def _stop(executor):
    """Ends a run early (a task failed, the caller stopped reading): cancels what has not
    started and ends the workers now, rather than waiting for their tasks to finish."""
    processes = list((executor._processes or {}).values())  # 3.11 has no public terminate_workers
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join()


# ---- Ray -----------------------------------------------------------------------------------

class AttemptLog:
    """Counts the attempts of each task of one Ray run (a Ray actor on the caller's node): a
    retried task learns it is a retry, and the caller hears of it with the result."""

    def __init__(self):
        self.attempts = {}

    def start(self, index: int) -> int:
        self.attempts[index] = self.attempts.get(index, 0) + 1
        return self.attempts[index]


def _crash_once(item) -> None:
    """The CRASH_ONCE fault (see there): a SIGKILL of this worker at its first report of the run."""
    folder = os.environ.get(CRASH_ONCE)
    if not folder:
        return
    try:
        os.close(os.open(os.path.join(folder, "crashed"), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return  # this run's one crash has happened
    os.kill(os.getpid(), signal.SIGKILL)


def _ray_call(setup, log, index: int, task):
    run, function, initializer, initargs = setup
    attempt = _ray().get(log.start.remote(index))
    if _this.run != run:  # Ray keeps its worker processes between runs: set up once per run
        _this.start(function, initializer, initargs, None, None, run)
    reports = []

    def keep(item):
        reports.append(item)
        _crash_once(item)

    _this.report = keep
    return _call(index, task), reports, attempt


def _ray():
    try:
        import ray
    except ImportError:
        raise RuntimeError("the ray backend needs Ray: pip install 'drake_grasp[ray]' (or ray)") from None
    return ray


def connect_ray(workers: int, address: str | None = None):
    """Ray, joined to the cluster at `address` (else $RAY_ADDRESS) or, with neither, started here
    with `workers` CPUs (Ray refuses a CPU count for a cluster it joins); once per process."""
    ray = _ray()
    if not ray.is_initialized():
        address = address or os.environ.get("RAY_ADDRESS")
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    return ray


def _on_ray(tasks, workers, setup, progress, address, retried, resources):
    ray = connect_ray(workers, address)
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    here = NodeAffinitySchedulingStrategy(node_id=ray.get_runtime_context().get_node_id(), soft=False)
    log = ray.remote(num_cpus=0, scheduling_strategy=here)(AttemptLog).remote()
    # Ray keeps its worker processes and hands them any later task; it keys them by runtime
    # environment, so one naming the task's function gives each kind of task (collection, Table 2,
    # training) processes of its own, as the local pool's spawned workers are: a process that
    # rendered (VTK) and then imported torchvision crashed (SIGSEGV in free, tests/test_ray_cluster.py
    # Table 1 after the collection tests).
    kind = {"env_vars": {"DRAKE_GRASP_RAY_TASK": f"{_unwrapped(setup[0]).__module__}.{_name(setup[0])}"}}
    remote = ray.remote(**{"runtime_env": kind, **resources}, max_retries=RAY_TASK_RETRIES,
                        retry_exceptions=False)(_ray_call)
    shared = ray.put((uuid.uuid4().hex, *setup))
    index_of = {remote.remote(shared, log, index, task): index for index, task in enumerate(tasks)}
    pending = list(index_of)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            result, reports, attempts = ray.get(ready[0])
            for item in reports if progress is not None else ():
                progress(item)
            if attempts > 1 and retried is not None:
                retried(index_of[ready[0]], attempts)
            yield result
    finally:
        for ref in pending:  # the caller stopped early or a task failed: nothing runs on for nobody
            ray.cancel(ref, force=True)
        ray.kill(log)
