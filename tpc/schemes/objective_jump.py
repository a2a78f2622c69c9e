"""The objective stage's jump under max-min fairness (setting ``objective_jump``, model §10).

A max-min SCA ends where no step lifts the smallest rate: often a point where the UAVs' rates
are not equal, a local optimum of the epigraph form that more steps do not leave. The jump starts
from the stage's best answer (its horizon, its slots) and runs two phases:

1. the sum rate with soft minimum rates, every UAV's ``r_k = (1 + delta) * v * w_k`` (``v`` the
   answer's max-min value, ``w_k`` its weights, ``delta`` the setting): the objective minus
   :data:`JUMP_PENALTY` times the total shortfall (:class:`tpc.model.objective.Objective`'s
   ``penalty``, the same cone form as the penalised first phase of minimum rates). It moves every
   UAV towards a target a little above the answer's bottleneck, without holding any at its rate;
2. max-min again from where it ends.

The jump's answer is kept when its exact max-min value is higher (ties: the stage's answer), so the
stage with the jump is never below the stage without it. Every iterate passes the exact checker, as
in every loop of the stage.
"""

from __future__ import annotations

import dataclasses
import time


from tpc.model.block import Block
from tpc.model.checker import check, evaluate_objective, require_feasible
from tpc.model.objective import Objective
from tpc.model.observe import Observer
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings
from tpc.model.solution import Solution

#: The jump's first phase: objective lost per bit/s/Hz of shortfall below the targets (the
#: default of ``objective_penalty_start``, chosen there; not tuned for the jump).
JUMP_PENALTY = 20.0


def jump_applies(objective: Objective, settings: Settings) -> bool:
    """Whether the stage jumps: max-min without minimum rates, ``objective_jump > 0`` (and, in
    :func:`jump`, an answer whose max-min value is > 0: targets of 0 would be no targets)."""
    return settings.objective_jump > 0 and objective.kind == "max-min" and objective.min_rates_bps_hz is None


def jump(scenario: Scenario, settings: Settings, observer: Observer, objective: Objective,
         blocks: list[tuple[str, Block]], solution: Solution) -> Solution:
    """``solution`` (the stage's best answer, checked) or, when higher, the jump's answer from it
    (module docstring), with the jump's loops and phases (``jump:penalty``, ``jump:max-min``; on
    the whole horizon beside the half ``jump:whole:...``) added to its objective stage."""
    if not jump_applies(objective, settings) or not solution.stages["objective"].info.value > 0:
        return solution
    from tpc.schemes.objective_stage import full_horizon, run_phase  # the stage imports this module

    t0 = time.perf_counter()
    report = solution.stages["objective"]
    info = report.info
    label = info.kept
    block = dict(blocks)[label]
    first = label == blocks[0][0]
    K, sl = scenario.K, slice(1, block.M + 1)
    targets = (1.0 + settings.objective_jump) * info.value * objective.uav_weights(K)
    soft = dataclasses.replace(block, objective=Objective("sum", min_rates_bps_hz=tuple(targets),
                                                          penalty=JUMP_PENALTY))
    prefix = "objective/jump" + ("" if first else "/" + label)
    r1 = run_phase(soft, solution.q[:, :, sl].copy(), solution.p[:, sl].copy(), settings, prefix + "/penalty", observer)
    r2 = run_phase(block, r1.q, r1.p, settings, prefix, observer)
    q_full, p_full = full_horizon(scenario, solution.q, label, r2.q, r2.p)
    checked = check(scenario, q_full, p_full, tol=settings.check_tol)
    require_feasible(checked, "objective jump")
    value = evaluate_objective(checked, objective)
    tag = "jump:" + ("" if first else f"{label}:")
    gained = value.value > info.value
    new_info = dataclasses.replace(
        info, phases=info.phases + [tag + "penalty", tag + objective.kind],
        start_values={**(info.start_values or {"sum": info.value}), "jump": value.value},
        **({"value": value.value, "start": "jump"} if gained else {}))
    dt = time.perf_counter() - t0
    stage = dataclasses.replace(report, loops=report.loops + [r1, r2], info=new_info, wall_time_s=report.wall_time_s + dt,
                                outcome=",".join([report.outcome, r1.outcome.value, r2.outcome.value]))
    stages = {**solution.stages, "objective": stage}
    wall = None if solution.wall_time_s is None else solution.wall_time_s + dt
    if not gained:
        return dataclasses.replace(solution, stages=stages, wall_time_s=wall)
    return dataclasses.replace(solution, q=q_full, p=p_full, check=checked, stages=stages, wall_time_s=wall)


__all__ = ["JUMP_PENALTY", "jump", "jump_applies"]
