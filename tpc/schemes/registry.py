"""The one registry of schemes and baselines: name -> :class:`Scheme`.

Every place that names schemes reads them here: ``tpc solve --scheme`` and ``tpc compare``
(:mod:`tpc.cli`), :func:`tpc.solve` (:func:`tpc.schemes.pipeline.solve`), the sweep file's ``schemes``
and its tasks (:mod:`tpc.sweep.spec`, :mod:`tpc.sweep.tasks`) and the replication's sweep figures
and numbers (``replication/fig_sweep.py``, ``replication/sweep_numbers.py``).

    joint            the default: hover candidates judged end to end, per-slot power, refinement
    pipeline         the seed's fly-hover-fly method as this package runs it
    seed             the same three steps exactly as the seed report describes them
    full-horizon     the seed's benchmark: SCA over all N slots from the pipeline's SCA start
    initial          baseline: the pipeline's initial trajectory at P_max (no SCA; layered if feasible)
    trajectory-only  ablation: the pipeline with every power held at P_max
    power-only       ablation: the pipeline with the flight positions held at their SCA start
    orthogonal       baseline: round-robin TDMA at P_max on the pipeline's trajectory
    ipopt            baseline: IPOPT (CasADi) on the whole problem from the pipeline's SCA start

A record names its solve function as ``"module:function"`` (resolved on use, as an entry point
is), so importing this module costs nothing (the command line builds its choices from it
before NumPy is imported) and no solver module imports it back. The function is called as
``run(scenario, settings, observer, objective)`` and returns a checked
:class:`tpc.model.solution.Solution`; ``objective`` is None for the seed's sum. A scheme with
``own_objective`` poses the objective itself; the others return their sum-rate solution and
:func:`tpc.schemes.pipeline.solve` runs the objective stage on it (model §10).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
from typing import Any, Callable

from tpc.core.errors import InputError, did_you_mean


class UnknownSchemeError(InputError):
    """A scheme name that is not in :data:`REGISTRY` (one line listing the known ones)."""


class MissingExtraError(InputError):
    """A scheme whose optional extra is not installed (one line naming the extra to install)."""


@dataclasses.dataclass(frozen=True)
class Scheme:
    """One scheme or baseline of the registry.

    Attributes
    ----------
    name : str
        What ``--scheme``, ``tpc.solve(scheme=...)`` and a sweep file's ``schemes`` take.
    description : str
        One line: what it computes.
    run : str or callable
        The solve function, ``"module:function"`` (resolved by :meth:`solver`) or the function
        itself: ``run(scenario, settings, observer, objective) -> Solution``, checked.
    baseline : bool
        A comparison point (an ablation or another method), not a method of this package.
    extra : str or None
        The optional dependency group (``pyproject.toml`` extras) it needs, e.g. ``baselines``.
    extra_module : str or None
        The module of that extra whose presence makes the scheme available (e.g. ``casadi``).
    own_objective : bool
        It poses a non-sum objective itself (else the objective stage runs on its sum answer).
    ablation : bool
        Under another objective a sweep values its sum-rate answer as it is (no objective stage).
    starts_from_pipeline : bool
        It starts from the pipeline's solution of the same scenario (a sweep shares that solve
        between such tasks through its pipeline cache, :mod:`tpc.sweep.tasks`).
    own_time : bool
        A sweep row's wall time is its own computation (``initial`` and ``orthogonal`` report the
        pipeline's, whose trajectory they reuse): the run-time figures show only these.
    """

    name: str
    description: str
    run: str | Callable[..., Any]
    baseline: bool = False
    extra: str | None = None
    extra_module: str | None = None
    own_objective: bool = False
    ablation: bool = False
    starts_from_pipeline: bool = False
    own_time: bool = True

    @property
    def available(self) -> bool:
        """Whether its extra (if any) is installed; looked up without importing it."""
        return self.extra_module is None or importlib.util.find_spec(self.extra_module) is not None

    def require_available(self) -> None:
        """:class:`MissingExtraError` (one line naming the extra) unless :attr:`available`."""
        if not self.available:
            raise MissingExtraError(f"scheme '{self.name}' needs the optional extra '{self.extra}' "
                                    f"({self.extra_module} is not installed): pip install '.[{self.extra}]'")

    def solver(self) -> Callable[..., Any]:
        """The solve function (imported on first use; its extra is checked first)."""
        self.require_available()
        if callable(self.run):
            return self.run
        module, _, name = self.run.partition(":")
        return getattr(importlib.import_module(module), name)


_P = "tpc.schemes.pipeline:"
#: The registry, in the order the command line and the documents list it.
REGISTRY: dict[str, Scheme] = {s.name: s for s in (
    Scheme("joint", "the default, the best method: hover candidates judged end to end, per-slot power, refinement",
           _P + "run_joint"),
    Scheme("pipeline", "the seed report's three-step fly-hover-fly method with this package's on/off hover starts "
           "and accelerations", _P + "run_pipeline"),
    Scheme("seed", "the same three steps exactly as the seed report describes them (tpc.schemes.pipeline.SEED_EXACT)",
           _P + "run_seed"),
    Scheme("full-horizon", "the seed's benchmark: SCA over all N slots at once from the pipeline's SCA start",
           _P + "run_full_horizon", baseline=True, own_objective=True, starts_from_pipeline=True),
    Scheme("initial", "baseline: the pipeline's initial trajectory at P_max, no SCA (the layered one; its feasible "
           "SCA start when the layering breaks a constraint)", _P + "run_initial",
           baseline=True, own_objective=True, starts_from_pipeline=True, own_time=False),
    Scheme("trajectory-only", "ablation: the pipeline with every power held at P_max", _P + "run_trajectory_only",
           baseline=True, ablation=True),
    Scheme("power-only", "ablation: the pipeline with the flight positions held at their SCA start",
           _P + "run_power_only", baseline=True, ablation=True),
    Scheme("orthogonal", "baseline: TDMA (one UAV per slot at P_max; the objective's time split) on the pipeline's "
           "trajectory", _P + "run_orthogonal", baseline=True, own_objective=True, starts_from_pipeline=True,
           own_time=False),
    Scheme("ipopt", "baseline: IPOPT (CasADi) on the whole non-convex problem from the pipeline's SCA start",
           _P + "run_ipopt", baseline=True, extra="baselines", extra_module="casadi", own_objective=True,
           starts_from_pipeline=True),
)}
DEFAULT_SCHEME = "joint"


def names() -> tuple[str, ...]:
    """Every scheme of the registry, in its order (those whose extra is missing too: running one
    gives the one-line :class:`MissingExtraError`)."""
    return tuple(REGISTRY)


def get(name: str) -> Scheme:
    """The record of ``name``; :class:`UnknownSchemeError` (one line, the known names) otherwise."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownSchemeError(f"unknown scheme '{name}'{did_you_mean(name, REGISTRY)} "
                                 f"(known: {', '.join(REGISTRY)})") from None


def baselines() -> tuple[str, ...]:
    """The baselines (:attr:`Scheme.baseline`), in registry order: what a method is compared with."""
    return tuple(n for n, s in REGISTRY.items() if s.baseline)


def own_time() -> tuple[str, ...]:
    """The schemes whose wall time is their own computation (:attr:`Scheme.own_time`)."""
    return tuple(n for n, s in REGISTRY.items() if s.own_time)


def help_text() -> str:
    """The schemes in one paragraph, ``name (description); ...`` (``tpc solve --help``)."""
    return "; ".join(f"{s.name} ({s.description}" + (f"; needs the extra '{s.extra}'" if s.extra else "") + ")"
                     for s in REGISTRY.values())


__all__ = ["DEFAULT_SCHEME", "MissingExtraError", "REGISTRY", "Scheme", "UnknownSchemeError", "baselines", "get",
           "help_text", "names", "own_time"]
