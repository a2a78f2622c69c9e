"""dask worker preload of :mod:`tpc.sweep`'s embedded LocalCluster: the worker process gets
``PR_SET_PDEATHSIG`` = SIGKILL, so it dies with the sweep driver that started it, even when the
driver is SIGKILLed (no orphaned workers); its warm process and task processes then die with it
in turn. The worker's warm process (:mod:`tpc.sweep.isolation`) is started here, so that it
imports the solver while the cluster starts rather than at the worker's first task."""

from __future__ import annotations


def dask_setup(worker=None) -> None:  # called by distributed in the worker process
    from tpc.sweep.isolation import prestart, set_pdeathsig

    set_pdeathsig()
    try:
        prestart()
    except Exception:  # noqa: BLE001 - without it the first task starts the warm process (or a fresh one)
        pass
