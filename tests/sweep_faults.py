"""Fault-injection schemes for the sweep tests, loaded into :mod:`tpc.sweep` through the environment
variable ``TPC_SWEEP_SCHEME_MODULES=tests.sweep_faults`` (set for the client AND the workers: the
task processes import this module by name, from the repository root on their PYTHONPATH).

``_test-raise`` raises an unexpected RuntimeError inside the task, ``_test-tpcerror`` a deliberate
SolverError, ``_test-hang`` sleeps forever (times out), ``_test-exit`` ends its process with
``os._exit(3)`` (a dead task process), ``_test-wait`` waits until the file named by
``TPC_SWEEP_TEST_GATE`` exists and then succeeds with no numbers, ``_test-whoami`` reports its
process (pid, parent, whether the solver was imported before it ran, whether an earlier task's
variable ``TPC_SWEEP_TEST_LEAK`` is set; then it sets it).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from tpc.core.errors import SolverError

#: The value of TPC_SWEEP_SCHEME_MODULES that loads this module.
MODULE = "tests.sweep_faults"
GATE_ENV = "TPC_SWEEP_TEST_GATE"


def _raise(spec: dict[str, Any]) -> dict[str, Any]:
    raise RuntimeError("injected failure (test scheme _test-raise)")


def _tpcerror(spec: dict[str, Any]) -> dict[str, Any]:
    raise SolverError("injected solver failure (test scheme _test-tpcerror)")


def _hang(spec: dict[str, Any]) -> dict[str, Any]:
    while True:
        time.sleep(1.0)


def _exit(spec: dict[str, Any]) -> dict[str, Any]:
    os._exit(3)


def _wait(spec: dict[str, Any]) -> dict[str, Any]:
    gate = Path(os.environ.get(GATE_ENV, "/nonexistent/gate"))
    while not gate.exists():
        time.sleep(0.1)
    return {}


def _whoami(spec: dict[str, Any]) -> dict[str, Any]:
    import sys

    leak = os.environ.get("TPC_SWEEP_TEST_LEAK")
    os.environ["TPC_SWEEP_TEST_LEAK"] = "set by an earlier task"
    return {"pid": os.getpid(), "ppid": os.getppid(), "preloaded": "tpc.schemes.pipeline" in sys.modules, "leak": leak}


SCHEMES = {"_test-raise": _raise, "_test-tpcerror": _tpcerror, "_test-hang": _hang, "_test-exit": _exit,
           "_test-wait": _wait, "_test-whoami": _whoami}
