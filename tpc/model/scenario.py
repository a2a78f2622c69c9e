"""Scenario: the frozen, validated description of one TPC instance (model §1).

The TOML schema (table ``[scenario]``, and the optional ``[settings]`` table of
:class:`tpc.model.settings.Settings` fields and ``[objective]`` table; docs/scenario-and-sweep-files.md)
is a public interface: fields may be added, never renamed. :func:`load_scenario` keeps the two
optional tables on the scenario (:attr:`Scenario.settings`, :attr:`Scenario.objective`), and
:func:`tpc.schemes.pipeline.solve` uses them when it is given none, exactly as ``tpc solve`` does.
All values are SI, with the unit in the field name; dB/dBm fields are converted once, in
:mod:`tpc.core.units`. Every rule is enforced at construction, and a broken rule raises
:class:`~tpc.core.errors.ScenarioError` with one line naming the field, the value and the rule.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from tpc.core import units
from tpc.core.durable import read_toml_bounded
from tpc.core.errors import ScenarioError, ScenarioWarning, SettingsError, did_you_mean
from tpc.model.objective import Objective, objective_from_table
from tpc.model.settings import Settings, settings_from_table

#: Field name -> (python type accepted, required). Order is the documented order.
_SCALAR_FIELDS: dict[str, tuple[type, bool]] = {
    "name": (str, True),
    "slots": (int, True),
    "slot_s": (float, False),
    "h_min_m": (float, True),
    "h_max_m": (float, True),
    "v_level_mps": (float, True),
    "v_ascend_mps": (float, True),
    "v_descend_mps": (float, True),
    "d_min_m": (float, True),
    "p_max_w": (float, True),
    "bandwidth_hz": (float, True),
    "noise_psd_dbm_per_hz": (float, True),
    "gain_1m_db": (float, True),
    "allow_slot_above_bound": (bool, False),
}
_ARRAY_FIELDS = ("uav_start_m", "bs_m")
#: The fields of :class:`Scenario` that are not part of the ``[scenario]`` table: the file's
#: ``[settings]`` and ``[objective]`` (how to solve it, not what it is; not compared, not in
#: :meth:`Scenario.to_dict`).
FILE_PARTS = ("settings", "objective")
#: Largest K accepted: the solver's cone count grows as K^2 per slot.
MAX_UAVS = 64
#: Largest N accepted (keeps a typo like 3e9 from allocating the machine away).
MAX_SLOTS = 100_000
#: Vertical step of one slot, and horizontal reach of half the horizon, relative to h_max, at or
#: below which the solver flies level (:attr:`Scenario.level_flight`) or stays at the starts
#: (:attr:`Scenario.stationary`); 1e-6 is the exact checker's default altitude tolerance.
LEVEL_REACH_REL = 1e-6
#: Legal values that are probably unit slips (:func:`unit_slips`; a warning, never an error): a
#: bandwidth below 1 kHz (``bandwidth_hz = 10`` meant 10 MHz: the SNR comes out ~60 dB too high;
#: the narrowest cellular carrier, NB-IoT's, is 180 kHz), and a power limit of 10 W or more
#: (``p_max_w = 30`` meant 30 dBm = 1 W; small UAV radios transmit well below 10 W).
UNIT_SLIP_BANDWIDTH_HZ = 1e3
UNIT_SLIP_P_MAX_W = 10.0


def slot_bound_s(d_min_m: float, v_level_mps: float, v_ascend_mps: float, v_descend_mps: float) -> float:
    """Eq. (6.2): the longest slot for which two UAVs cannot pass through each other within one
    slot, ``d_min / sqrt(4 V_L^2 + (V_A + V_D)^2)``."""
    return d_min_m / math.sqrt(4.0 * v_level_mps**2 + (v_ascend_mps + v_descend_mps) ** 2)


def _fail(field: str, value: Any, rule: str, row: int | None = None) -> ScenarioError:
    """One line naming the field (and, for ``uav_start_m``/``bs_m``, the 0-based ``row`` as the
    1-based row and UAV/BS number a person reads), the value and the rule."""
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    where = "" if row is None else f" {_row_name(field, row)}"
    return ScenarioError(f"scenario field '{field}'{where} = {text}: {rule}")


def _row_name(field: str, row: int) -> str:
    """Row ``row`` (0-based) of a (K, 3) field in words: ``row 3 (UAV 3)``."""
    return f"row {row + 1} ({'BS' if field == 'bs_m' else 'UAV'} {row + 1})"


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Scenario:
    """One TPC instance. Construct with keywords, or load with :func:`load_scenario`.

    Arrays: ``uav_start_m`` and ``bs_m`` have shape (K, 3) in metres; UAV k starts and ends at
    ``uav_start_m[k]`` and serves the BS at ``bs_m[k]``. ``slot_s`` defaults to the (6.2) bound.

    ``settings`` and ``objective`` (:data:`FILE_PARTS`) are the scenario file's ``[settings]`` and
    ``[objective]`` tables (None when the file has none): :func:`tpc.schemes.pipeline.solve` uses them
    when it is given no ``settings`` / ``objective`` of its own (an explicit one wins whole), as
    ``tpc solve`` does (its ``--set`` and ``--objective`` change single fields on top). They say
    how to solve the instance, not what it is: equality, hashing and :meth:`to_dict` ignore them,
    :meth:`replace` keeps them.
    """

    name: str
    slots: int
    h_min_m: float
    h_max_m: float
    v_level_mps: float
    v_ascend_mps: float
    v_descend_mps: float
    d_min_m: float
    p_max_w: float
    bandwidth_hz: float
    noise_psd_dbm_per_hz: float
    gain_1m_db: float
    uav_start_m: np.ndarray  # [K, 3]
    bs_m: np.ndarray  # [K, 3]
    slot_s: float | None = None
    allow_slot_above_bound: bool = False
    settings: Settings | None = dataclasses.field(default=None, compare=False, repr=False)
    objective: Objective | None = dataclasses.field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        if self.settings is not None and not isinstance(self.settings, Settings):
            raise _fail("settings", self.settings, "must be a tpc.model.settings.Settings or None")
        if self.objective is not None and not isinstance(self.objective, Objective):
            raise _fail("objective", self.objective, "must be a tpc.model.objective.Objective or None")
        if not isinstance(self.name, str) or not self.name.strip():
            raise _fail("name", self.name, "must be a non-empty string")
        if "\n" in self.name or len(self.name) > 200:
            raise _fail("name", self.name, "must be one line of at most 200 characters")
        if not isinstance(self.slots, (int, np.integer)) or isinstance(self.slots, bool):
            raise _fail("slots", self.slots, "must be an integer (number of decision slots N)")
        set_("slots", int(self.slots))
        if not 1 <= self.slots <= MAX_SLOTS:
            raise _fail("slots", self.slots, f"must satisfy 1 <= slots <= {MAX_SLOTS}")
        if not isinstance(self.allow_slot_above_bound, (bool, np.bool_)):
            raise _fail("allow_slot_above_bound", self.allow_slot_above_bound, "must be true or false")
        set_("allow_slot_above_bound", bool(self.allow_slot_above_bound))
        for field in ("h_min_m", "h_max_m", "v_level_mps", "v_ascend_mps", "v_descend_mps",
                      "d_min_m", "p_max_w", "bandwidth_hz", "noise_psd_dbm_per_hz", "gain_1m_db"):
            set_(field, _as_finite_float(field, getattr(self, field)))
        for field in ("v_level_mps", "d_min_m", "p_max_w", "bandwidth_hz"):
            if getattr(self, field) <= 0.0:
                raise _fail(field, getattr(self, field), "must be > 0")
        if self.h_min_m < 0.0:
            raise _fail("h_min_m", self.h_min_m, "must be >= 0 (altitude above ground)")
        if self.h_max_m <= 0.0:
            raise _fail("h_max_m", self.h_max_m, "must be > 0 (the UAVs fly above the ground)")
        if self.h_min_m > self.h_max_m:
            raise _fail("h_min_m", self.h_min_m, f"must be <= h_max_m = {self.h_max_m} (equal: fixed-altitude flight)")
        for field in ("v_ascend_mps", "v_descend_mps"):
            value = getattr(self, field)
            if value < 0.0 or (value == 0.0 and self.h_min_m < self.h_max_m):
                raise _fail(field, value, "must be > 0 (or >= 0 when h_min_m = h_max_m: fixed-altitude flight)")
        if not -250.0 <= self.noise_psd_dbm_per_hz <= 0.0:
            raise _fail("noise_psd_dbm_per_hz", self.noise_psd_dbm_per_hz,
                        "must lie in [-250, 0] dBm/Hz (thermal noise is about -174)")
        if not -200.0 <= self.gain_1m_db <= 0.0:
            raise _fail("gain_1m_db", self.gain_1m_db, "must lie in [-200, 0] dB (a gain at 1 m)")

        bound = slot_bound_s(self.d_min_m, self.v_level_mps, self.v_ascend_mps, self.v_descend_mps)
        if self.slot_s is None:
            set_("slot_s", bound)
        else:
            set_("slot_s", _as_finite_float("slot_s", self.slot_s))
            if self.slot_s <= 0.0:
                raise _fail("slot_s", self.slot_s, "must be > 0")
            if self.slot_s > bound * (1.0 + 1e-9) and not self.allow_slot_above_bound:
                raise _fail("slot_s", self.slot_s,
                            f"exceeds the eq. (6.2) bound {bound:.11g} s; lower it, omit it for "
                            "the default, or set allow_slot_above_bound = true")

        starts = _as_points("uav_start_m", self.uav_start_m)
        bss = _as_points("bs_m", self.bs_m)
        if starts.shape[0] != bss.shape[0]:
            raise _fail("bs_m", f"{bss.shape[0]} rows",
                        f"must have one row per UAV (uav_start_m has {starts.shape[0]} rows)")
        set_("uav_start_m", starts)
        set_("bs_m", bss)
        if self.objective is not None:
            self.objective.check_size(starts.shape[0])
        tol = 1e-9 * max(1.0, self.h_max_m)
        for k, z in enumerate(starts[:, 2]):
            if not self.h_min_m - tol <= z <= self.h_max_m + tol:
                raise _fail("uav_start_m", starts[k].tolist(),
                            f"altitude must lie in [h_min_m, h_max_m] = [{self.h_min_m}, {self.h_max_m}]", k)
        for k, z in enumerate(bss[:, 2]):
            if z >= self.h_min_m:
                raise _fail("bs_m", bss[k].tolist(),
                            f"BS altitude must be below h_min_m = {self.h_min_m} (a ground station)", k)
        gaps = np.linalg.norm(starts[:, None, :] - starts[None, :, :], axis=-1)
        j, k = np.triu_indices(starts.shape[0], 1)
        close = np.flatnonzero(gaps[j, k] < self.d_min_m * (1.0 - 1e-9))
        if close.size:
            i = close[0]
            raise _fail("uav_start_m", starts[k[i]].tolist(),
                        f"is {gaps[j[i], k[i]]:.6g} m from {_row_name('uav_start_m', int(j[i]))}; starts must be "
                        f"at least d_min_m = {self.d_min_m} m apart", int(k[i]))

    # ---- derived quantities (SI) -------------------------------------------------------------
    @property
    def K(self) -> int:  # noqa: N802 (the paper's symbol)
        """Number of UAV-BS pairs."""
        return int(self.uav_start_m.shape[0])

    @property
    def N(self) -> int:  # noqa: N802
        """Number of decision slots."""
        return self.slots

    @property
    def noise_w(self) -> float:
        """Noise power B * N_0 in watts."""
        return units.noise_power_w(self.noise_psd_dbm_per_hz, self.bandwidth_hz)

    @property
    def gain_1m(self) -> float:
        """Channel power gain at 1 m, linear."""
        return units.db_to_linear(self.gain_1m_db)

    @property
    def gamma0_per_w(self) -> float:
        """gamma_0 = G_0 / (B N_0) in 1/W (m^2 folded in: SNR = gamma0 * p / d^2)."""
        return self.gain_1m / self.noise_w

    @property
    def slot_bound_s(self) -> float:
        """The eq. (6.2) bound for this scenario."""
        return slot_bound_s(self.d_min_m, self.v_level_mps, self.v_ascend_mps, self.v_descend_mps)

    @property
    def horizon_s(self) -> float:
        """T = N * T_s."""
        return self.slots * self.slot_s

    @property
    def half_slots(self) -> int:
        """c = ceil(N / 2): the most slots a UAV may spend flying out (model §5)."""
        return (self.slots + 1) // 2

    @property
    def fixed_altitude(self) -> bool:
        """h_min = h_max: every UAV flies at that one altitude (the vertical limits are moot)."""
        return self.h_min_m == self.h_max_m

    @property
    def level_flight(self) -> bool:
        """The solver keeps every UAV at its start altitude: with a fixed altitude, or when the
        vertical limit of one slot, min(V_A, V_D) T_s, is at most :data:`LEVEL_REACH_REL` of h_max
        (a climb the exact checker's altitude tolerance cannot tell from none; posed as a climb,
        a start at h_min could not even enter the convex steps' margin-tightened band, h_min +
        margin h_max, in its first slot; issue 25, item 13). Start = end, so a UAV can never be
        further than min(V_A, V_D) T_s ceil(N/2) from its start altitude. A :attr:`stationary`
        scenario flies level too."""
        step = min(self.v_ascend_mps, self.v_descend_mps) * self.slot_s
        return self.fixed_altitude or step <= LEVEL_REACH_REL * self.h_max_m or self.stationary

    @property
    def stationary(self) -> bool:
        """The solver keeps every UAV at its start: the horizontal reach of half the horizon,
        V_L T_s ceil(N/2), is at most :data:`LEVEL_REACH_REL` of h_max. Such moves change no
        link's gain by more than about that fraction, and they are far below what the convex
        steps resolve (a step's answer is accurate to about solver_tol * length_scale_m, while the
        exact checker measures a move against V_L T_s: d_min_m = 3e-8 or slot_s = 3e-8 gave
        rejected steps; issue 25, item 13). The hover points are then the starts and only the
        powers are optimised (a climb or descent alone is not searched)."""
        return self.v_level_mps * self.slot_s * self.half_slots <= LEVEL_REACH_REL * self.h_max_m

    @property
    def symmetric(self) -> bool:
        """Lemma 1 applies (V_A = V_D, or level flight, where the vertical limits are moot; start
        = end always holds here)."""
        return self.v_ascend_mps == self.v_descend_mps or self.level_flight

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        # Equal scenarios (same to_dict()) must hash equal; the fields are frozen and read-only.
        freeze = lambda v: tuple(map(freeze, v)) if isinstance(v, list) else v  # noqa: E731
        return hash(tuple((k, freeze(v)) for k, v in self.to_dict().items()))

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form, the same keys as the TOML ``[scenario]`` table (not the
        :data:`FILE_PARTS`)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name in FILE_PARTS:
                continue
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return out

    def to_toml(self) -> str:
        """TOML text that :func:`load_scenario` reads back to an equal scenario, with its
        ``settings`` (the fields that differ from the defaults) and ``objective`` as the
        ``[settings]`` and ``[objective]`` tables."""
        lines = ["[scenario]"]
        for key, value in self.to_dict().items():
            lines.append(f"{key} = {_toml_value(value)}")
        if self.settings is not None:
            default = Settings().to_dict()
            lines += ["", "[settings]"] + [f"{key} = {_toml_value(value)}" for key, value
                                           in self.settings.to_dict().items() if value != default[key]]
        if self.objective is not None:
            lines += ["", "[objective]", f"kind = {_toml_value(self.objective.kind)}"]
            for key in ("weights", "min_rates_bps_hz"):
                value = getattr(self.objective, key)
                if value is not None:
                    lines.append(f"{key} = {_toml_value([float(v) for v in value])}")
        return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        # TOML basic strings: escape backslash, quote and every control character but tab.
        return '"' + "".join(
            "\\\\" if c == "\\" else '\\"' if c == '"' else
            f"\\u{ord(c):04X}" if (ord(c) < 0x20 and c != "\t") or ord(c) == 0x7F else c
            for c in value
        ) + '"'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return str(value)


def _as_finite_float(field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _fail(field, value, "must be a number")
    out = float(value)
    if not math.isfinite(out):
        raise _fail(field, value, "must be finite (no NaN or inf)")
    return out


def _as_points(field: str, value: Any) -> np.ndarray:
    """A (K, 3) read-only float array of finite numbers, 1 <= K <= MAX_UAVS."""
    if isinstance(value, np.ndarray):
        rows = value.tolist()
    else:
        rows = value
    if not isinstance(rows, (list, tuple)) or len(rows) == 0:
        raise _fail(field, value, "must be a non-empty list of [x, y, z] rows")
    if len(rows) > MAX_UAVS:
        raise _fail(field, f"{len(rows)} rows", f"at most {MAX_UAVS} UAVs are supported")
    for i, row in enumerate(rows):
        if not isinstance(row, (list, tuple)) or len(row) != 3:
            raise _fail(field, row, "must be a list of 3 numbers [x, y, z] in metres", i)
        for c in row:
            if isinstance(c, bool) or not isinstance(c, (int, float, np.integer, np.floating)):
                raise _fail(field, row, "must hold numbers only", i)
            if not math.isfinite(float(c)):
                raise _fail(field, row, "must be finite (no NaN or inf)", i)
            if abs(float(c)) > 1e7:
                raise _fail(field, row, "coordinates must be within 1e7 m", i)
    arr = np.array(rows, dtype=float).reshape(len(rows), 3)
    arr.setflags(write=False)
    return arr


def scenario_from_dict(table: dict[str, Any]) -> Scenario:
    """Build a :class:`Scenario` from the ``[scenario]`` table of a TOML file."""
    if not isinstance(table, dict):
        raise ScenarioError("scenario: the [scenario] table is missing or not a table")
    known = set(_SCALAR_FIELDS) | set(_ARRAY_FIELDS)
    unknown = sorted(set(table) - known)
    if unknown:
        raise _fail(unknown[0], table[unknown[0]],
                    f"is not a scenario field{did_you_mean(unknown[0], sorted(known))} "
                    f"(known: {', '.join(sorted(known))})")
    kwargs: dict[str, Any] = {}
    for key, (typ, required) in _SCALAR_FIELDS.items():
        if key not in table:
            if required:
                raise ScenarioError(f"scenario field '{key}' is missing; it is required")
            continue
        value = table[key]
        if typ is int and (isinstance(value, bool) or not isinstance(value, int)):
            raise _fail(key, value, "must be an integer")
        if typ is str and not isinstance(value, str):
            raise _fail(key, value, "must be a string")
        if typ is bool and not isinstance(value, bool):
            raise _fail(key, value, "must be true or false")
        kwargs[key] = value
    for key in _ARRAY_FIELDS:
        if key not in table:
            raise ScenarioError(f"scenario field '{key}' is missing; it is required")
        kwargs[key] = table[key]
    return Scenario(**kwargs)


def unit_slips(scenario: Scenario) -> list[str]:
    """One line per legal but implausible value of ``scenario`` that is probably a unit slip
    (:data:`UNIT_SLIP_BANDWIDTH_HZ`, :data:`UNIT_SLIP_P_MAX_W`); :func:`load_scenario` warns with
    each (:class:`~tpc.core.errors.ScenarioWarning`)."""
    out = []
    if scenario.bandwidth_hz < UNIT_SLIP_BANDWIDTH_HZ:
        out.append(f"scenario field 'bandwidth_hz' = {scenario.bandwidth_hz!r} is below "
                   f"{UNIT_SLIP_BANDWIDTH_HZ:g} Hz: the field is in Hz (10 MHz is 1.0e7); solving as given")
    if scenario.p_max_w >= UNIT_SLIP_P_MAX_W:
        out.append(f"scenario field 'p_max_w' = {scenario.p_max_w!r} is {UNIT_SLIP_P_MAX_W:g} W or more: the "
                   f"field is in watts (if you meant {scenario.p_max_w:g} dBm, that is "
                   f"{units.dbm_to_w(scenario.p_max_w):.4g} W); solving as given")
    return out


#: The tables a scenario file may hold.
FILE_TABLES = ("scenario", "settings", "objective")


def read_scenario_file(path: str | Path) -> tuple[Scenario, dict[str, Any]]:
    """Read and validate a scenario TOML file: its :class:`Scenario` (:func:`load_scenario`) and
    its optional ``[settings]`` table as written (``{}`` when absent), already checked by building
    :class:`tpc.model.settings.Settings` from it. Any other top-level table or key is an error. Every
    failure is one :class:`ScenarioError` line. (The ``[objective]`` table: :func:`read_scenario_parts`.)"""
    scenario, table, _ = read_scenario_parts(path)
    return scenario, table


def read_scenario_parts(path: str | Path) -> tuple[Scenario, dict[str, Any], Objective | None]:
    """:func:`read_scenario_file` plus the file's optional ``[objective]`` table as a validated
    :class:`tpc.model.objective.Objective` (None when absent; model §10). The scenario carries both
    tables (:attr:`Scenario.settings`, :attr:`Scenario.objective`)."""
    path = Path(path)
    data = read_toml_bounded(path, "scenario file", ScenarioError)
    unknown = [key for key in data if key not in FILE_TABLES]
    if unknown:
        kind = "table" if isinstance(data[unknown[0]], dict) else "top-level key"
        hint = did_you_mean(unknown[0], FILE_TABLES if kind == "table" else _SCALAR_FIELDS)
        raise ScenarioError(f"scenario file '{path}': {kind} '{unknown[0]}' is not part of a scenario file{hint} "
                            f"(known tables: [{'], ['.join(FILE_TABLES)}]; scenario fields go under [scenario])")
    if "scenario" not in data:
        raise ScenarioError(f"scenario file '{path}': has no [scenario] table")
    try:
        scenario = scenario_from_dict(data["scenario"])
    except ScenarioError as exc:
        raise ScenarioError(f"scenario file '{path}': {exc}") from None
    for slip in unit_slips(scenario):
        warnings.warn(ScenarioWarning(f"scenario file '{path}': {slip}"), stacklevel=3)
    table = data.get("settings", {})
    try:
        settings = settings_from_table(table) if "settings" in data else None
    except SettingsError as exc:
        raise ScenarioError(f"scenario file '{path}': [settings]: {exc}") from None
    objective = None
    if "objective" in data:
        try:
            objective = objective_from_table(data["objective"], scenario.K)
        except ScenarioError as exc:
            raise ScenarioError(f"scenario file '{path}': [objective]: {exc}") from None
    scenario = scenario.replace(settings=settings, objective=objective)
    return scenario, dict(table), objective


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Its ``[scenario]`` table, and its optional ``[settings]`` and ``[objective]`` tables, kept on
    the scenario as :attr:`Scenario.settings` and :attr:`Scenario.objective` (None when absent).
    ``tpc.solve(scenario)`` then runs with them, as ``tpc solve FILE`` does;
    ``tpc.solve(scenario, settings)`` or ``objective=`` replaces them.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file (docs/scenario-and-sweep-files.md).

    Returns
    -------
    Scenario
        The validated scenario, its ``settings`` and ``objective`` attached.

    Raises
    ------
    ScenarioError
        On any failure (unreadable, malformed, a field out of range): one line naming the file
        and the field.
    """
    return read_scenario_parts(path)[0]
