"""Run independent experiment jobs (shape x model x seed, ...) through one small interface.

``run_jobs(fn, jobs)`` calls ``fn(**job)`` for every job and returns the results in job order. Backends:
``"local"`` (default): a process pool on this machine (``workers`` processes, 1 = in-process, for debugging);
``"ray"``: Ray tasks (``pip install ray``), on a running cluster if ``RAY_ADDRESS`` is set, else a fresh local
instance (started for the call and shut down after it, never one left by ``ray start``; its workers run at
niceness 0, like the local pool).
``fn`` must be a module-level function (picklable) and jobs plain dicts of picklable values.
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Dict, List, Optional, Sequence

BACKENDS = ("local", "ray")


def _call(fn, job):
    # One torch thread per job: jobs run side by side, each must not oversubscribe the cores.
    import torch

    torch.set_num_threads(1)
    return fn(**job)


def run_jobs(fn: Callable[..., Any], jobs: Sequence[Dict[str, Any]], backend: str = "local",
             workers: Optional[int] = None, progress: bool = True) -> List[Any]:
    """Results of ``fn(**job)`` for each job, in order. Raises the first job's exception if any job fails."""
    jobs = list(jobs)
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    if not jobs:
        return []
    if backend == "ray":
        return _run_ray(fn, jobs, progress)
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    if workers <= 1:
        return [_call(fn, job) for job in _progress(jobs, progress)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_call, fn, job) for job in jobs]
        bar = _bar(len(futures), progress)
        try:
            for f in as_completed(futures):
                if f.exception() is not None:  # fail fast: do not wait for the rest of the grid
                    for other in futures:
                        other.cancel()
                    raise f.exception()
                bar.update(1)
        finally:
            bar.close()
        return [f.result() for f in futures]


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _bar(total, enabled):
    if not enabled:
        return _NoBar()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="jobs", unit="job", leave=False)


def _progress(items, enabled):
    if not enabled:
        return items
    from tqdm.auto import tqdm

    return tqdm(items, desc="jobs", unit="job", leave=False)


def _run_ray(fn, jobs, progress):
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ValueError("the ray backend needs the 'ray' package: pip install 'liesvf[cluster]'") from exc
    started = False
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS")
        # Without RAY_ADDRESS: "local" always starts a fresh instance. ray.init() with no address would attach to
        # whatever `ray start` left running on this machine (someone else's, or a dead one after a kill) and then
        # refuse num_cpus / runtime_env.
        kwargs = {} if address else {"num_cpus": os.cpu_count() or 1, "runtime_env": _local_runtime_env(fn)}
        # Ray starts its workers at niceness 15; on a busy machine they then get a small share of the CPU
        # (measured: 8x slower than the local pool). A local instance runs them at the niceness of the local
        # backend instead, unless the caller set RAY_worker_niceness.
        saved = os.environ.get("RAY_worker_niceness")
        if not address and saved is None:
            os.environ["RAY_worker_niceness"] = "0"
        try:
            ray.init(address=address or "local", include_dashboard=False, log_to_driver=False, **kwargs)
        finally:
            if saved is None:
                os.environ.pop("RAY_worker_niceness", None)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_call)
        refs = [remote.remote(fn, job) for job in jobs]
        bar, pending = _bar(len(refs), progress), list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                ray.get(done)  # raises the job's exception now, not after the whole grid
                bar.update(len(done))
        finally:
            bar.close()
        return ray.get(refs)
    finally:
        if started:
            ray.shutdown()


def _local_runtime_env(fn) -> dict:
    """Let local Ray workers import ``fn``'s package even when it is not installed (``PYTHONPATH=python``):
    they are started by the raylet, not forked from this process, so they do not see this ``sys.path``."""
    import sys

    roots = []
    for name in (getattr(fn, "__module__", "") or "", __name__):
        top = sys.modules.get(name.split(".")[0])
        path = getattr(top, "__file__", None)
        if path:
            path = os.path.dirname(os.path.abspath(path))
            root = os.path.dirname(path) if hasattr(top, "__path__") else path  # a package sits in its root
            if root not in roots:
                roots.append(root)
    roots += [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p not in roots]
    return {"env_vars": {"PYTHONPATH": os.pathsep.join(roots)}} if roots else {}
