"""Certified quality (issue 30): globally optimal powers for a fixed trajectory, and an upper
bound on the objective over every feasible trajectory.

**Powers** (:func:`certify_powers`). With the positions fixed the sum rate (or a weighted sum,
the separable kinds of :mod:`tpc.model.objective`) separates over slots; each slot is K-link power
control with interference treated as noise over the box [0, P_max]^K. Its rate is of mixed
monotonic form (Matthiesen, Hellings, Jorswieck, Utschick, "Mixed monotonic programming for fast
global optimization", IEEE TSP 68, 2020, arXiv 1910.07853):

    f(p) = F(p, p),   F(x, y) = sum_k w_k log2(1 + g_kk x_k / (1 + sum_{j != k} g_jk y_j)),

F increasing in x and decreasing in y, so on a box [l, u] every point has f <= F(u, l) (the
*upper corner* for the own signal, the *lower corner* for the interference). Branch and bound
splits the box with the largest bound; a box is dropped once F(u, l) <= best + tol, so the
answer is within ``tol`` of the global optimum. The tolerance is **absolute**, in bit/s/Hz per
slot (``relative=True``: relative to the slot's best value).

**Trajectories** (:func:`sbar_upper_bound`). Dropping the separation constraint and the
coupling of slots by the speed limits, slot n's sum rate is at most the global maximum over the
positions each UAV can reach in n steps from its start and still return from in N + 1 - n
(a disc of radius V_L T_s min(n, N+1-n) times an altitude interval) and over the power box.
The same branch and bound runs over position boxes as well: each gain is bounded from above by
the box's point nearest its BS (own signal) and from below by the farthest (interference),
``g_jk in [gamma0 / d_max^2, gamma0 / d_min^2]``, and the power bound above takes the upper gain
for the own signal and the lower gain for interference. Slots whose reach set is contained in
a computed one share its bound; the largest reach set gives the hover bound.

Everything is vectorised over instances (slots or reach sets): every open box of every instance
sits in one array. Results are deterministic for a given tolerance, box budget and time limit;
the time limit is checked only between rounds, and the result says whether it (or the box
budget) cut the search (:attr:`BnBResult.limited_by`).
"""


from tpc.certify.boxes import concave_bound, rate_upper_bound, reduce_boxes, slot_value_bits
from tpc.certify.file import CERTIFICATE_JSON, certificate_lines, certificate_payload, read_certificate, trajectory_fingerprint, write_certificate
from tpc.certify.powers import PowerCertificate, SEPARABLE, certify_powers, separable_weights
from tpc.certify.search import BnBResult, branch_and_bound
from tpc.certify.trajectories import SbarBound, bound_slots, reach_sets, sbar_upper_bound
from tpc.model.channel import gain_bounds

__all__ = ["gain_bounds", "rate_upper_bound", "concave_bound", "reduce_boxes", "slot_value_bits", "branch_and_bound", "BnBResult", "PowerCertificate", "certify_powers", "reach_sets", "bound_slots", "SbarBound", "sbar_upper_bound", "separable_weights", "SEPARABLE", "CERTIFICATE_JSON", "certificate_payload", "write_certificate", "read_certificate", "certificate_lines", "trajectory_fingerprint"]
