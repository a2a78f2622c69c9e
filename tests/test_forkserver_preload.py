"""tpc.run.forkserver_preload: importing it arms the importing process's death signal (Linux
PR_SET_PDEATHSIG = SIGKILL); the fork server of the local workers imports it first. (That the
workers and their fork server then die with a SIGKILLed solve: tests/test_signals.py.)"""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")

#: Prints this process's death signal (prctl PR_GET_PDEATHSIG = 2), after running ``{before}``.
PROBE = """
import ctypes, sys
{before}
libc = ctypes.CDLL(None, use_errno=True)
sig = ctypes.c_int(-1)
assert libc.prctl(2, ctypes.byref(sig), 0, 0, 0) == 0
print(sig.value)
"""


def _death_signal(before: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", PROBE.format(before=before)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_importing_it_arms_sigkill_as_the_death_signal():
    assert _death_signal("")[0] == "0"  # a fresh interpreter has none
    assert _death_signal("import tpc.run.forkserver_preload")[0] == str(int(signal.SIGKILL))
