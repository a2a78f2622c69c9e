"""The errata table of REPLICATION.md: what is wrong in the seed report (and in what it says of its
authors' code), of which kind, the corrected form, and what demonstrates it.

Kinds: ``error`` (the printed statement is false; a test evaluates the printed form and shows it
fails), ``inconsistency`` and ``typo`` (the text contradicts itself; shown by quoting it),
``omission`` (a value the report never gives), ``extension`` and ``improvement`` (not an error:
the package goes beyond what the seed claims or does it more simply). ``verifiable`` says whether
this package can show it: rows that rest on the seed authors' code or data cannot, since the
package includes neither and the seed report names no repository, URL or commit.

``tests/test_errata.py::test_every_test_the_errata_table_names_exists`` keeps the table honest.
"""

from __future__ import annotations

from typing import Any

#: Why rows resting on the authors' code and data are not verifiable here.
NOT_VERIFIABLE = ("not verifiable from this package: it rests on the seed authors' code or data, which "
                  "the package does not include and the seed report does not cite (no URL, no commit)")


def rows(n: dict[str, Any]) -> list[dict[str, str]]:
    """The errata rows; ``n`` is numbers.json (for the computed witnesses)."""
    w = n["nonconvexity"]
    return [
        {"kind": "error", "where": "eqs. 13c, 13d, 14 and the first term of eq. 16",
         "what": "the amplitudes carry the index `a[k,j]` (UAV k; j is the summation index over UAVs) where `a_j` "
                 "(UAV j, slot n) is meant: read literally the interference of UAV k does not depend on the "
                 "other UAVs' powers, and the first term of eq. 16 is not tight at its expansion point",
         "fixed": "`I_k = gamma_0 sum_{j != k} a_j^2 / d_jk`; first term of (16) with `a_bar_j^2`",
         "shown": "`tests/test_errata.py::test_printed_interference_ignores_the_other_uavs`, "
                  "`tests/test_errata.py::test_printed_eq16_first_term_is_not_tight`; corrected: "
                  "`tests/test_surrogate.py::test_surrogate_is_tight_at_expansion_point`",
         "verifiable": "yes"},
        {"kind": "error", "where": "eq. 16, last term",
         "what": "garbled: numerator `a_[j,k,n] + 2 (q_bar_j - s_k)^T (q_j - q_bar_j)` adds a length to an "
                 "amplitude; read as `a_j` it is not tight at the expansion point and, for P_max > 1 W, not a "
                 "lower bound",
         "fixed": "`- gamma_0 / (1 + I_bar_k) sum_{j != k} a_j^2 / l_jk(q_j)`",
         "shown": "`tests/test_errata.py::test_printed_eq16_last_term_is_neither_tight_nor_a_bound`; corrected: "
                  "`tests/test_surrogate.py::test_surrogate_is_a_lower_bound`",
         "verifiable": "yes"},
        {"kind": "error", "where": "the seed authors' code (eq. 17)",
         "what": "the collision linearisation is said to drop `- ||q_bar_k - q_bar_j||^2`; without it the "
                 "constraint is not an inner approximation (it admits a pair 15 m apart); their published "
                 "trajectory is said to bring two UAVs to 15.9 m < d_min",
         "fixed": "eq. 17 as printed in the report",
         "shown": "`tests/test_errata.py::test_linearisation_without_the_norm_term_admits_collisions` (the "
                  "formula); that the authors' code does this, and the 15.9 m: " + NOT_VERIFIABLE,
         "verifiable": "partly"},
        {"kind": "error", "where": "Lemma 1, proof",
         "what": "R_1 sums slots 2..(N+1)/2 and R_2 slots (N+1)/2+1..N+1: halves of unequal length (the "
                 "middle slot is in R_2), so mirroring 'the larger' can lower the objective; N odd assumed",
         "fixed": "compare two halves of floor(N/2) slots each, mirror the better, keep the middle; any N",
         "shown": "`tests/test_errata.py::test_printed_lemma1_halves_are_unequal_and_can_pick_the_worse_half`; "
                  "corrected: `tests/test_lemmas.py::test_lemma1_odd_n`, `tests/test_lemmas.py::test_lemma1_even_n`",
         "verifiable": "yes"},
        {"kind": "error", "where": "Lemma 2, proof",
         "what": "holding slot M's position until M0 and keeping slot M0+1 'will not violate any constraints' is "
                 "false: the step M0 -> M0+1 can break the speed limit",
         "fixed": "in a symmetric solution hold slot m until N+1-m; the return leg is the mirror of the out leg "
                  "(model §5)",
         "shown": "`tests/test_errata.py::test_printed_lemma2_construction_breaks_the_speed_limit`",
         "verifiable": "yes"},
        {"kind": "extension", "where": "Lemma 1",
         "what": "not an error: the seed assumes V_A = V_D; with V_A != V_D mirroring turns a climb into a "
                 "descent at the wrong limit, so the package solves the return leg on its own",
         "fixed": "return leg solved apart when V_A != V_D",
         "shown": "`tests/test_lemmas.py::test_lemma1_counterexample_when_ascend_and_descend_differ`, "
                  "`tests/test_pipeline.py::test_asymmetric_vertical_speeds_solve_the_return_leg_apart`",
         "verifiable": "yes"},
        {"kind": "error", "where": "section V.B",
         "what": "calls the hover problem (10) convex and solves it 'by interior point'",
         "fixed": f"it is non-convex: along UAV 1's hover position the sum rate is {w['f_a']:.3f} and "
                  f"{w['f_b']:.3f} at two points but {w['f_mid']:.3f} < {w['chord_mid']:.3f} at their midpoint; "
                  "solved by SCA",
         "shown": "`replication/measures.py::nonconcavity_witness`, "
                  "`tests/test_errata.py::test_hover_problem_is_not_concave`",
         "verifiable": "yes"},
        {"kind": "inconsistency", "where": "section IV against section V.B",
         "what": "section IV solves (10) with 'the same SCA algorithm'; section V.B with an interior-point "
                 "method, as if (10) were convex",
         "fixed": "SCA (section IV's reading)", "shown": "the seed text; the witness of the row above",
         "verifiable": "yes"},
        {"kind": "typo", "where": "section V.B, step 2",
         "what": "'use algorithm (2) to obtain the optimal M by solving (11)': Algorithm 2 decides the "
                 "feasibility of (12); (11) is the flight problem",
         "fixed": "(12)", "shown": "the seed text (section IV, Algorithm 2)", "verifiable": "yes"},
        {"kind": "improvement", "where": "section III",
         "what": "not an error: bisection on M for the collision-free relaxation of (12) is correct (the "
                 "feasibility is monotone in M) but unnecessary",
         "fixed": "closed form m_L = max_k max(ceil(dxy/(V_L T_s)), ceil(dz+/(V_A T_s)), ceil(dz-/(V_D T_s)))",
         "shown": "`tests/test_errata.py::test_closed_form_m_l_is_the_relaxed_minimum`",
         "verifiable": "yes"},
        {"kind": "error", "where": "eq. 9",
         "what": "the hover weight (N+1)/2 - M drops one hover slot: the full-horizon objective is 2 x (9) + S_h, "
                 "not a multiple of (9); with the hover point a variable (as in (9)) the two rank trajectories "
                 "differently. Harmless in (11), where the hover point and power are fixed and S_h is a constant",
         "fixed": "full horizon: 2 sum_{n<m} S[n] + (N + 2 - 2m) S_h",
         "shown": "`tests/test_errata.py::test_printed_eq9_weight_is_not_the_full_horizon_objective`; "
                  "`tpc/algorithms/assembly.py`",
         "verifiable": "yes"},
        {"kind": "omission", "where": "section V.A",
         "what": "P_max and N never stated",
         "fixed": f"P_max = {n['seed']['p_max_w']:g} W, N = {n['seed']['N']}; the sensitivity runs vary both",
         "shown": "this document (sensitivity)", "verifiable": "yes"},
        {"kind": "error", "where": "section V.C (Fig. 3); the seed authors' code",
         "what": "the text quotes Fig. 3 in 'bit per second' while the rate (5.1) is B log2(1 + SNR): with the "
                 "stated parameters the values are far from any rate in bit/s; the code is said to use dB "
                 "values as linear numbers and scale rates by B x 1024",
         "fixed": "SI units, rates in bit/s/Hz",
         "shown": "the unit question above (the text); the code part: " + NOT_VERIFIABLE,
         "verifiable": "partly"},
        {"kind": "error", "where": "Figs. 1-2; the seed authors' code",
         "what": "trajectories said to be spline-smoothed (60 times) before plotting, with plotted hover "
                 "altitudes 92 m and 97 m below H_min = 100 m",
         "fixed": "plot the optimised slots themselves", "shown": NOT_VERIFIABLE, "verifiable": "no"},
    ]


def markdown(table: list[dict[str, str]]) -> str:
    out = ["| # | kind | where | what is wrong | corrected form | shown by | verifiable here |",
           "|---|---|---|---|---|---|---|"]
    for i, r in enumerate(table, 1):
        out.append(f"| {i} | {r['kind']} | {r['where']} | {r['what']} | {r['fixed']} | {r['shown']} | {r['verifiable']} |")
    return "\n".join(out)


def proof_errors(table: list[dict[str, str]]) -> list[int]:
    """The (1-based) rows that are errors in a proof."""
    return [i for i, r in enumerate(table, 1) if r["kind"] == "error" and "proof" in r["where"]]
