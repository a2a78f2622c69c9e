"""Sensitivity to the parameters the seed never states: P_max and the horizon N.
Writes results/sensitivity/p_max=<W>/ and results/sensitivity/slots=<N>/ (pipeline runs, the seed's
method) and results/sensitivity-joint/<run>/ (the default scheme, side by side)."""

from __future__ import annotations

from replication.common import cached, seed_scenario
from tpc.schemes.pipeline import solve
from tpc.model.settings import Settings

P_MAX_W = (0.01, 0.1, 1.0, 10.0)
SLOTS = (201, 321, 481)
SETTINGS = Settings()


def runs() -> list[tuple[str, dict]]:
    """(name, scenario changes) of every sensitivity run; seed-k4 itself is p_max=1, slots=321."""
    out = [(f"sensitivity/p_max={p:g}", {"p_max_w": p}) for p in P_MAX_W]
    out += [(f"sensitivity/slots={n}", {"slots": n}) for n in SLOTS]
    return out


def main() -> None:
    base = seed_scenario()
    print("sensitivity:")
    for name, changes in runs():
        sc = base.replace(**changes)  # same name: a run equal to seed-k4 is reused, not re-solved
        cached(name, sc, SETTINGS, "pipeline", lambda sc=sc: solve(sc, SETTINGS, scheme="pipeline"))
        cached(joint_name(name), sc, SETTINGS, "joint", lambda sc=sc: solve(sc, SETTINGS, scheme="joint"))


def joint_name(name: str) -> str:
    """The cache folder of the default scheme's run beside the pipeline run ``name``."""
    return name.replace("sensitivity/", "sensitivity-joint/", 1)


if __name__ == "__main__":
    main()
