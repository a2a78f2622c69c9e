"""tpc.run.cores: the usable cores (CPU affinity and cgroup quota, never the host's count) and the
worker counts that 0 (auto) resolves to."""

from __future__ import annotations

import pytest

from tpc.model.settings import Settings
from tpc.run import cores


def _cgroup(tmp_path, files: dict[str, str], own: str = "0::/\n"):
    """A fake cgroup tree under tmp_path/cg (``files``: relative path -> text) and a fake
    /proc/self/cgroup (``own``); returns (root, proc_cgroup) for usable_cores."""
    root = tmp_path / "cg"
    root.mkdir()
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    proc = tmp_path / "proc-cgroup"
    proc.write_text(own)
    return str(root), str(proc)


@pytest.mark.parametrize("files, own, affinity, expected", [
    ({}, "0::/\n", {0, 1, 2, 3}, 4),  # no quota: the affinity set
    ({"cpu.max": "max 100000\n"}, "0::/\n", {0, 1, 2, 3}, 4),  # v2, no limit
    ({"cpu.max": "200000 100000\n"}, "0::/\n", {0, 1, 2, 3, 4, 5, 6, 7}, 2),  # v2 quota of 2 cores
    ({"cpu.max": "150000 100000\n"}, "0::/\n", set(range(8)), 2),  # 1.5 cores: rounded up
    ({"cpu.max": "50000 100000\n"}, "0::/\n", set(range(8)), 1),  # half a core: at least 1
    ({"cpu.max": "400000 100000\n"}, "0::/\n", {0, 1}, 2),  # the affinity is tighter
    ({"a/b/cpu.max": "100000 100000\n", "a/cpu.max": "300000 100000\n"}, "0::/a/b\n", set(range(8)), 1),
    ({"a/cpu.max": "300000 100000\n"}, "0::/a/b\n", set(range(8)), 3),  # an ancestor's quota
    ({"cpu/cpu.cfs_quota_us": "300000\n", "cpu/cpu.cfs_period_us": "100000\n"}, "4:cpu,cpuacct:/\n",
     set(range(8)), 3),  # cgroup v1
    ({"cpu,cpuacct/cpu.cfs_quota_us": "-1\n", "cpu,cpuacct/cpu.cfs_period_us": "100000\n"}, "4:cpu,cpuacct:/\n",
     {0, 1, 2}, 3),  # v1 without a quota
    ({"cpu.max": "garbage\n"}, "0::/\n", {0, 1, 2}, 3),  # unreadable: ignored
])
def test_usable_cores_reads_affinity_and_cgroup_quota(tmp_path, files, own, affinity, expected):
    root, proc = _cgroup(tmp_path, files, own)
    assert cores.usable_cores(affinity, root=root, proc_cgroup=proc) == expected


def test_usable_cores_is_not_the_host_count(tmp_path, monkeypatch):
    """This process's own affinity (a fake one here) wins over os.cpu_count()."""
    monkeypatch.setattr(cores.os, "sched_getaffinity", lambda pid: {5})
    monkeypatch.setattr(cores.os, "cpu_count", lambda: 64)
    root, proc = _cgroup(tmp_path, {})
    assert cores.usable_cores(root=root, proc_cgroup=proc) == 1


def test_auto_worker_counts_follow_usable_cores(monkeypatch):
    """0 (auto) is usable_cores() for the local pools (capped at the tasks and 4 per usable core)
    and twice it for the hover candidates (at most one per candidate)."""
    from tpc.schemes import joint

    monkeypatch.setattr(cores, "usable_cores", lambda *a, **k: 3)
    monkeypatch.setattr(joint, "usable_cores", lambda *a, **k: 3)
    assert cores.resolved_workers(0) == 3 and cores.resolved_workers(5) == 5
    assert cores.capped_workers(0, 10) == 3 and cores.capped_workers(0, 2) == 2
    assert cores.capped_workers(100) == 4 * 3
    st = Settings()
    assert (st.candidate_workers, st.parallel_workers, st.segment_workers) == (0, 0, 0)
    assert joint._workers(st, 10) == 6 and joint._workers(st, 3) == 3
    assert joint._workers(st.replace(candidate_workers=1), 3) == 1
