"""Where a sweep's runs execute: this process, or Ray tasks (local or a cluster).

A backend takes run specs (:class:`vibrogym.tasks.sweep.RunSpec`) with :meth:`submit` and
gives back ``(spec, result)`` pairs, in the order they finish, from :meth:`next`; the
driver (:func:`vibrogym.tasks.sweep.run_sweep`) decides what to submit, the backend only
executes. With Ray, placement, queueing and retries of lost workers are Ray's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from vibrogym.errors import MissingDependencyError

__all__ = ["THREAD_ENV", "LazyBackend", "RayBackend", "SerialBackend"]

#: Thread caps of the workers' numerical libraries (torch gets one thread from ``train``).
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class Backend(Protocol):
    """What the sweep driver calls on a backend (see the module docstring)."""

    def submit(self, spec: Any) -> None: ...
    def pending(self) -> int: ...
    def next(self) -> tuple[Any, dict]: ...
    def close(self) -> None: ...


class SerialBackend:
    """Runs the submitted specs in this process, one after another, in submission order.

    Parameters
    ----------
    run : the function of one run (:func:`vibrogym.tasks.sweep.train_run`).
    """

    def __init__(self, run):
        self.run = run
        self.queue: list = []

    def submit(self, spec: Any) -> None:
        self.queue.append(spec)

    def pending(self) -> int:
        return len(self.queue)

    def next(self) -> tuple[Any, dict]:
        spec = self.queue.pop(0)
        return spec, self.run(spec)

    def close(self) -> None:
        self.queue.clear()


class RayBackend:
    """Submits every spec as a Ray task of one CPU; :meth:`next` waits for any to finish.

    Parameters
    ----------
    run : the function of one run (:func:`vibrogym.tasks.sweep.train_run`), importable on
        the workers.
    workers : CPUs of the local Ray instance this starts when Ray is not initialised and no
        ``address`` is given.
    address : a Ray cluster's address (``ray.init(address=...)``).

    A Ray instance already initialised in this process is used as it is and left running.
    """

    def __init__(self, run, workers: int, address: str | None):
        try:
            import ray
        except ModuleNotFoundError as exc:
            raise MissingDependencyError(
                "--backend ray needs Ray (pip install 'vibrogym[sweep]'); or use --backend serial",
                name=exc.name,
            ) from None
        self.ray = ray
        self.started = not ray.is_initialized()
        if self.started:
            kw = (
                {"address": address}
                if address
                else {"num_cpus": int(workers), "include_dashboard": False}
            )
            ray.init(log_to_driver=False, runtime_env={"env_vars": dict(THREAD_ENV)}, **kw)
        self.remote = ray.remote(num_cpus=1)(run)
        self.refs: dict = {}

    def submit(self, spec: Any) -> None:
        self.refs[self.remote.remote(spec)] = spec

    def pending(self) -> int:
        return len(self.refs)

    def next(self) -> tuple[Any, dict]:
        ready, _ = self.ray.wait(list(self.refs), num_returns=1)
        spec = self.refs.pop(ready[0])
        try:
            return spec, self.ray.get(ready[0])
        except self.ray.exceptions.RayError as exc:  # a worker died (OOM, node lost)
            return spec, {
                "row": {"dir": spec.dest, "label": spec.label()},
                "error": f"{type(exc).__name__}: {exc}",
            }

    def close(self) -> None:
        for ref in self.refs:
            self.ray.cancel(ref, force=True)
        self.refs.clear()
        if self.started:
            self.ray.shutdown()


class LazyBackend:
    """A backend started on the first :meth:`submit` (a rerun with nothing left to train
    never starts Ray)."""

    def __init__(self, make: Callable[[], Backend]):
        self.make = make
        self.backend: Backend | None = None

    def submit(self, spec: Any) -> None:
        if self.backend is None:
            self.backend = self.make()
        self.backend.submit(spec)

    def pending(self) -> int:
        return 0 if self.backend is None else self.backend.pending()

    def next(self) -> tuple[Any, dict]:
        if self.backend is None:
            raise RuntimeError("LazyBackend.next() before any submit()")
        return self.backend.next()

    def close(self) -> None:
        if self.backend is not None:
            self.backend.close()
