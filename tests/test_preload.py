"""The dask worker preload of a sweep's LocalCluster (tpc.sweep.preload): its workers, their warm
processes and tasks die with a SIGKILLed driver (PR_SET_PDEATHSIG)."""

from __future__ import annotations

import pytest

from tests.helpers import alive as _alive
from tests.helpers import descendants as _descendants


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [1.5, 3.0, 6.0])
def test_sweep_workers_and_tasks_die_with_a_sigkilled_driver(tmp_path, reliability, delay_s):
    """SIGKILL of `tpc sweep` while its LocalCluster starts or runs hanging tasks: every worker
    and task process is gone soon after (PR_SET_PDEATHSIG in the workers via tpc.sweep.preload,
    and in each task process, which also checks that its worker is still its parent). The hanging
tasks are tests/sweep_faults.py's ``_test-hang``."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from tests import sweep_faults
    from tests.helpers import REPO_ROOT, SEED_K4
    from tpc import sweep as sw

    (tmp_path / "base.toml").write_text(SEED_K4.read_text())
    (tmp_path / "w.toml").write_text('[sweep]\nname = "orphans"\nbase = "base.toml"\n'
                                     'schemes = ["_test-hang"]\ndraws = 1\ntimeout_s = 600\n'
                                     '[grid]\np_max_w = [1.0, 2.0, 3.0, 4.0]\n')
    env = {**os.environ, sw.SCHEME_MODULES_ENV: sweep_faults.MODULE}
    proc = subprocess.Popen([sys.executable, "-m", "tpc.sweep", str(tmp_path / "w.toml"), "--out", str(tmp_path / "o"),
                             "--workers", "4"], cwd=REPO_ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    for line in proc.stdout:
        if "to run" in line:
            break
    time.sleep(delay_s)
    seen = _descendants(proc.pid)
    proc.kill()
    proc.wait()
    proc.stdout.close()
    deadline = time.monotonic() + 60  # a safety net, not a timing assertion
    while time.monotonic() < deadline and any(_alive(p) for p in seen):
        time.sleep(0.2)
    left = [p for p in seen if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left, left
    reliability("[12.6] SIGKILL of a sweep driver while its workers start or run", "no worker or task process outlives it")


_PRELOAD_IN_A_FRESH_PROCESS = """
import ctypes, json, signal
import tpc.sweep.isolation as isolation
from tpc.sweep.preload import dask_setup

started = []
def failing_prestart():
    started.append(True)
    raise RuntimeError("the warm process could not start")

isolation.prestart = failing_prestart
libc = ctypes.CDLL(None, use_errno=True)
before = ctypes.c_int(-1)
libc.prctl(2, ctypes.byref(before), 0, 0, 0)  # PR_GET_PDEATHSIG
dask_setup(worker=None)
after = ctypes.c_int(-1)
libc.prctl(2, ctypes.byref(after), 0, 0, 0)
print(json.dumps([before.value, after.value, int(signal.SIGKILL), started]))
"""


def test_the_preload_sets_the_parent_death_signal_and_survives_a_warm_process_that_fails():
    """dask_setup (what distributed calls in a new worker) gives the process PR_SET_PDEATHSIG =
    SIGKILL, and a warm process that cannot start does not stop the worker (its first task then
    starts one). Run in a fresh interpreter: the signal would otherwise stay on the test process."""
    import json
    import subprocess
    import sys

    from tests.helpers import REPO_ROOT

    out = subprocess.run([sys.executable, "-c", _PRELOAD_IN_A_FRESH_PROCESS], cwd=REPO_ROOT, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    before, after, sigkill, started = json.loads(out.stdout.strip().splitlines()[-1])
    assert before == 0 and after == sigkill and started == [True]
