"""Imported first by the fork server of tpc's local workers (:class:`tpc.run.pool.LocalPool`)
when it starts: the fork server gets ``PR_SET_PDEATHSIG`` = SIGKILL, so it dies at once with the
process that started it, even when that process is SIGKILLed, and its workers (whose death signal
is armed against it, their parent) die with it in turn. Without it the fork server ended only once
it noticed its "alive" pipe close and its interpreter had shut down, while the workers computed on.
(Had that process died before this ran, the fork server finds the pipe closed and ends.)"""

from __future__ import annotations

from tpc.run.pool import set_pdeathsig

set_pdeathsig()
