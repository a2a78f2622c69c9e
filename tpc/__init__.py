"""tpc: joint trajectory and power control for multi-UAV interference channels.

K UAVs each serve their own ground base station on one shared band; :func:`solve` chooses every
UAV's positions q [3, K, N+2] (metres) and transmit powers p [K, N+2] (watts) over N slots to
maximise the average sum rate S-bar (bit/s/Hz), under altitude, speed, separation and power limits
(``docs/tpc-model.md``). Every returned trajectory has passed the exact checker, :func:`check`.

    import tpc

    sc = tpc.load_scenario("replication/scenarios/seed-k4.toml")
    sol = tpc.solve(sc)                        # default scheme "joint"; a checked tpc.model.solution.Solution
    print(sol.average_sum_rate_bps_hz)         # S-bar, bit/s/Hz
    tpc.write_result("results/mine", sol)      # result.npz and summary.json

The names here are the ones a user needs: :func:`load_scenario`, :func:`solve`, :class:`Settings`,
:func:`check` and :func:`write_result`; everything else lives in its module (layout:
``docs/architecture.md``). They are imported on first use, so ``import tpc`` (and the command line,
``python -m tpc``) stays cheap.

``tpc.__version__`` is the installed distribution's version (package metadata); a source tree
that is not installed reports the version in its ``pyproject.toml`` with ``+source``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs; at run time see __getattr__
    from tpc.model.checker import check
    from tpc.schemes.pipeline import solve
    from tpc.io.result_folder import write_result
    from tpc.model.scenario import load_scenario
    from tpc.model.settings import Settings

#: public name -> the module that defines it
_PUBLIC = {
    "load_scenario": "tpc.model.scenario",
    "solve": "tpc.schemes.pipeline",
    "Settings": "tpc.model.settings",
    "check": "tpc.model.checker",
    "write_result": "tpc.io.result_folder",
}


def __getattr__(name: str) -> Any:  # PEP 562: looked up on first use, so importing tpc stays free
    if name == "__version__":
        from tpc.core.version import package_version

        globals()["__version__"] = version = package_version()
        return version
    if name in _PUBLIC:
        import importlib

        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'tpc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = ["__version__", "load_scenario", "solve", "Settings", "check", "write_result"]
