"""The cores this process may use and what a worker setting means: :func:`usable_cores` (CPU
affinity and the cgroup CPU quota, never the host's core count), a worker setting's 0 (auto)
(:func:`resolved_workers`), the cap on local worker processes (:func:`capped_workers`), and the
one BLAS-thread policy of every process tpc starts: one thread (:func:`limit_blas_threads` in
a local worker and its parent, :func:`one_blas_thread_env` for a fresh process).
Imports no other tpc module.
"""

from __future__ import annotations

import math
import os

#: A local pool gets at most this many worker processes per usable core (:func:`usable_cores`),
#: and never more than its tasks: parallel_workers = 256 for K = 8 groups started 258 processes
#: (issue 25).
MAX_WORKERS_PER_CORE = 4

#: Where :func:`usable_cores` looks for the cgroup CPU quota (v2 ``cpu.max``; v1
#: ``cpu.cfs_quota_us`` / ``cpu.cfs_period_us`` under ``cpu`` or ``cpu,cpuacct``).
CGROUP_ROOT = "/sys/fs/cgroup"


def _own_cgroups(proc_cgroup: str) -> list[str]:
    """The cgroup paths of this process from ``/proc/self/cgroup`` (``hierarchy:controllers:path``
    lines), for the v2 hierarchy ("0::") and the v1 cpu controller; [] when unreadable."""
    try:
        with open(proc_cgroup) as f:
            lines = f.read().splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) == 3 and (parts[0] == "0" or "cpu" in parts[1].split(",")):
            out.append(parts[2].strip("/"))
    return out


def _quota(path: str) -> float | None:
    """The CPU quota in cores set in the cgroup folder ``path`` (None: none set or unreadable)."""
    def read(name: str) -> str | None:
        try:
            with open(os.path.join(path, name)) as f:
                return f.read().strip()
        except OSError:
            return None

    text = read("cpu.max")  # v2: "QUOTA PERIOD" or "max PERIOD"
    if text is not None:
        parts = text.split()
        try:
            if parts and parts[0] != "max":
                return int(parts[0]) / int(parts[1] if len(parts) > 1 else 100000)
        except (ValueError, ZeroDivisionError):
            return None
        return None
    quota, period = read("cpu.cfs_quota_us"), read("cpu.cfs_period_us")  # v1: quota -1 = none
    try:
        if quota is not None and period is not None and int(quota) > 0 and int(period) > 0:
            return int(quota) / int(period)
    except ValueError:
        pass
    return None


def cgroup_cpu_quota(root: str = CGROUP_ROOT, proc_cgroup: str = "/proc/self/cgroup") -> float | None:
    """The tightest CPU quota (in cores, possibly fractional) of the cgroups this process runs in:
    cgroup v2 ``cpu.max`` or v1 ``cpu.cfs_quota_us / cpu.cfs_period_us``, looked up at ``root``,
    in its v1 ``cpu`` / ``cpu,cpuacct`` folders, and along this process's own cgroup path (from
    ``proc_cgroup``) and its ancestors. None when no quota is set (or nothing is readable)."""
    folders = []
    for base in (root, os.path.join(root, "cpu"), os.path.join(root, "cpu,cpuacct")):
        folders.append(base)
        for rel in _own_cgroups(proc_cgroup):
            parts = [p for p in rel.split("/") if p]
            folders += [os.path.join(base, *parts[:i]) for i in range(len(parts), 0, -1)]
    quotas = [q for q in (_quota(f) for f in dict.fromkeys(folders)) if q is not None and q > 0]
    return min(quotas) if quotas else None


def usable_cores(affinity: set[int] | None = None, root: str = CGROUP_ROOT,
                 proc_cgroup: str = "/proc/self/cgroup") -> int:
    """The CPU cores this process may use: its CPU affinity (``os.sched_getaffinity``; ``affinity``
    replaces it, for tests), capped by the cgroup CPU quota (:func:`cgroup_cpu_quota`, rounded up:
    a quota of 1.5 cores keeps 2 workers busy), at least 1; never the host's core count when
    either is known. What the worker settings' 0 (auto) means (:func:`resolved_workers`)."""
    if affinity is None:
        try:
            affinity = os.sched_getaffinity(0)
        except (AttributeError, OSError):  # not Linux
            affinity = None
    cores = len(affinity) if affinity else (os.cpu_count() or 1)
    quota = cgroup_cpu_quota(root, proc_cgroup)
    if quota is not None:
        cores = min(cores, math.ceil(quota - 1e-9))
    return max(1, cores)


def resolved_workers(workers: int) -> int:
    """A worker setting's value: ``workers``, or for 0 (auto) :func:`usable_cores`."""
    return workers if workers > 0 else usable_cores()


def capped_workers(workers: int, tasks: int | None = None) -> int:
    """How many local worker processes to start for ``workers`` asked (0: auto,
    :func:`usable_cores`): at most ``tasks`` (the most tasks one map will run at once; None: not
    known) and :data:`MAX_WORKERS_PER_CORE` per usable core, at least 1. Results do not depend on
    it (each task's answer is computed alone)."""
    cores = usable_cores()
    workers = workers if workers > 0 else cores
    cap = MAX_WORKERS_PER_CORE * cores
    if tasks is not None:
        cap = min(cap, tasks)
    return max(1, min(workers, cap))


#: The environment variables that set a fresh process's BLAS threads (OpenMP, OpenBLAS, MKL):
#: "1" in a process tpc starts from scratch (:func:`one_blas_thread_env`; the sweep's task processes).
BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread_env(env: dict[str, str]) -> dict[str, str]:
    """``env`` with every :data:`BLAS_THREAD_VARS` it does not set at "1" (a process started with it
    runs one BLAS thread, as dask's nanny sets for its workers; a value the user set is kept)."""
    for var in BLAS_THREAD_VARS:
        env.setdefault(var, "1")
    return env


def limit_blas_threads():
    """One BLAS thread in this process, now (returns the limit, to restore): every local worker of
    a :class:`tpc.run.pool.LocalPool` runs it first thing, and the process that started them while they run
    (the pool restores its limit when it closes). NumPy's OpenBLAS starts one thread per core in
    every process, and its threads spin for a while after each call, so two workers on two cores
    contended with four or six such threads: one K = 32 parallel flight iteration (32 one-UAV
    group steps on 2 workers) took 2.0-2.3 s with OpenBLAS's default threads and 1.2-1.35 s with
    OPENBLAS_NUM_THREADS=1 (2026-12-15, scratch measurement; BENCHMARKS.md, issue 16). A dask
    cluster's workers already start with OPENBLAS_NUM_THREADS=1 (distributed's default
    pre-spawn environment)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


__all__ = ["BLAS_THREAD_VARS", "CGROUP_ROOT", "MAX_WORKERS_PER_CORE", "capped_workers", "cgroup_cpu_quota",
           "limit_blas_threads", "one_blas_thread_env", "resolved_workers", "usable_cores"]
