"""dask worker preload of :mod:`tpc.sweep`'s embedded LocalCluster: the worker process gets
``PR_SET_PDEATHSIG`` = SIGKILL, so it dies with the sweep driver that started it, even when the
driver is SIGKILLed (no orphaned workers); its task processes then die with it in turn."""

from __future__ import annotations


def dask_setup(worker=None) -> None:  # called by distributed in the worker process
    from tpc.sweep.isolation import set_pdeathsig

    set_pdeathsig()
