"""Scenario loading, derived values and every validation rule (tpc/model/scenario.py)."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from helpers import SEED_K4, seed_k4, tiny
from tpc.core.errors import ScenarioError
from tpc.model.scenario import Scenario, load_scenario, read_scenario_file, scenario_from_dict, slot_bound_s

SEED_TABLE = tomllib.loads(SEED_K4.read_text(encoding="utf-8"))["scenario"]
REQUIRED = [k for k in SEED_TABLE if k != "slot_s"]


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value == math.inf else
                                                 "-inf" if value == -math.inf else repr(value))
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return str(value)


def write_table(tmp_path, table: dict, raw_extra: str = "") -> object:
    path = tmp_path / "scenario.toml"
    body = "\n".join(f"{k} = {_toml(v)}" for k, v in table.items())
    path.write_text("[scenario]\n" + body + "\n" + raw_extra, encoding="utf-8")
    return path


def load_with(tmp_path, **changes):
    """Load the seed table with some fields changed (a value of ... deletes the field)."""
    table = dict(SEED_TABLE)
    for key, value in changes.items():
        if value is ...:
            table.pop(key)
        else:
            table[key] = value
    return load_scenario(write_table(tmp_path, table))


def expect_error(tmp_path, field: str, **changes) -> str:
    """Loading with ``changes`` raises a one-line ScenarioError naming ``field``."""
    with pytest.raises(ScenarioError) as info:
        load_with(tmp_path, **changes)
    msg = str(info.value)
    assert "\n" not in msg
    assert f"'{field}" in msg, msg
    return msg


# ---- the seed scenario ---------------------------------------------------------------------------

def test_seed_k4_values():
    sc = seed_k4()
    assert sc.name == "seed-k4"
    assert sc.slots == sc.N == 321
    assert sc.slot_s == 0.48507125007
    assert (sc.h_min_m, sc.h_max_m) == (100.0, 200.0)
    assert (sc.v_level_mps, sc.v_ascend_mps, sc.v_descend_mps) == (20.0, 5.0, 5.0)
    assert sc.d_min_m == 20.0
    assert sc.p_max_w == 1.0
    assert sc.bandwidth_hz == 1e7
    assert sc.noise_psd_dbm_per_hz == -160.0
    assert sc.gain_1m_db == -50.0
    assert sc.allow_slot_above_bound is False
    assert sc.K == 4
    np.testing.assert_array_equal(sc.uav_start_m, [[0, 0, 100], [30, 0, 100], [0, 30, 100], [30, 30, 100]])
    np.testing.assert_array_equal(sc.bs_m, [[300, 0, 0], [100, 600, 0], [700, 700, 0], [100, 800, 0]])
    assert sc.symmetric
    assert sc.half_slots == 161


def test_seed_k4_derived_values():
    sc = seed_k4()
    assert sc.noise_w == pytest.approx(1e-12, rel=1e-12)
    assert sc.gain_1m == pytest.approx(1e-5, rel=1e-12)
    assert sc.gamma0_per_w == pytest.approx(1e7, rel=1e-12)
    assert sc.slot_bound_s == pytest.approx(20.0 / math.sqrt(1700.0), rel=1e-14)
    assert slot_bound_s(20.0, 20.0, 5.0, 5.0) == pytest.approx(0.485071250072666, rel=1e-14)
    assert sc.slot_s <= sc.slot_bound_s
    assert sc.horizon_s == pytest.approx(321 * 0.48507125007, rel=1e-15)


def test_seed_k4_arrays_are_read_only():
    sc = seed_k4()
    with pytest.raises(ValueError):
        sc.uav_start_m[0, 0] = 1.0
    with pytest.raises(ValueError):
        sc.bs_m[0, 0] = 1.0


def test_default_slot_is_the_bound(tmp_path):
    sc = load_with(tmp_path, slot_s=...)
    assert sc.slot_s == sc.slot_bound_s


# ---- validation rules, one test each -----------------------------------------------------------

@pytest.mark.parametrize("field, value", [
    ("name", 5), ("slots", 3.5), ("slots", True), ("h_min_m", "100"), ("v_level_mps", [20.0]),
    ("allow_slot_above_bound", 1), ("d_min_m", True), ("uav_start_m", "0,0,100"),
])
def test_wrong_type(tmp_path, field, value):
    expect_error(tmp_path, field, **{field: value})


def test_wrong_type_in_array_row(tmp_path):
    starts = [list(r) for r in SEED_TABLE["uav_start_m"]]
    starts[2][1] = "30"
    expect_error(tmp_path, "uav_start_m' row 3", uav_start_m=starts)
    bss = [list(r) for r in SEED_TABLE["bs_m"]]
    bss[0][0] = True
    expect_error(tmp_path, "bs_m' row 1", bs_m=bss)


@pytest.mark.parametrize("row", [[0, 0], [0, 0, 100, 1], 7, []])
def test_wrong_row_shape(tmp_path, row):
    starts = [list(r) for r in SEED_TABLE["uav_start_m"]]
    starts[1] = row
    expect_error(tmp_path, "uav_start_m' row 2", uav_start_m=starts)


def test_empty_array(tmp_path):
    expect_error(tmp_path, "uav_start_m", uav_start_m=[])


def test_k_mismatch(tmp_path):
    msg = expect_error(tmp_path, "bs_m", bs_m=SEED_TABLE["bs_m"][:3])
    assert "4 rows" in msg


@pytest.mark.parametrize("h_min", [200.001, 250.0])
def test_h_min_not_above_h_max(tmp_path, h_min):
    expect_error(tmp_path, "h_min_m", h_min_m=h_min)


def test_h_min_equal_to_h_max_is_fixed_altitude(tmp_path):
    """h_min_m = h_max_m is a fixed altitude (issue 25, item 14): accepted, with the starts at it
    and the vertical limits 0; starts off that altitude are still refused."""
    starts = [[r[0], r[1], 200.0] for r in SEED_TABLE["uav_start_m"]]
    sc = load_with(tmp_path, h_min_m=200.0, uav_start_m=starts, v_ascend_mps=0.0, v_descend_mps=0.0)
    assert sc.fixed_altitude and sc.level_flight
    expect_error(tmp_path, "uav_start_m", h_min_m=200.0)


def test_negative_h_min(tmp_path):
    expect_error(tmp_path, "h_min_m", h_min_m=-1.0)


@pytest.mark.parametrize("z", [99.0, 200.5])
def test_start_outside_altitude_band(tmp_path, z):
    starts = [list(r) for r in SEED_TABLE["uav_start_m"]]
    starts[3][2] = z
    expect_error(tmp_path, "uav_start_m' row 4", uav_start_m=starts)


def test_bs_not_below_band(tmp_path):
    bss = [list(r) for r in SEED_TABLE["bs_m"]]
    bss[1][2] = 100.0
    expect_error(tmp_path, "bs_m' row 2", bs_m=bss)


def test_starts_closer_than_d_min(tmp_path):
    starts = [list(r) for r in SEED_TABLE["uav_start_m"]]
    starts[1] = [19.0, 0.0, 100.0]  # 19 m from UAV 1
    msg = expect_error(tmp_path, "uav_start_m' row 2", uav_start_m=starts)
    assert "from row 1 (UAV 1)" in msg and "row 2 (UAV 2)" in msg  # 1-based, as a person counts


def test_starts_exactly_d_min_apart_accepted(tmp_path):
    starts = [list(r) for r in SEED_TABLE["uav_start_m"]]
    starts[1] = [20.0, 0.0, 100.0]
    starts[3] = [20.0, 30.0, 100.0]
    assert load_with(tmp_path, uav_start_m=starts).K == 4


@pytest.mark.parametrize("field", ["v_level_mps", "v_ascend_mps", "v_descend_mps", "d_min_m",
                                   "p_max_w", "bandwidth_hz"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive(tmp_path, field, value):
    expect_error(tmp_path, field, **{field: value})


def test_non_positive_slot(tmp_path):
    expect_error(tmp_path, "slot_s", slot_s=0.0)


@pytest.mark.parametrize("value", [0, -3])
def test_slots_below_one(tmp_path, value):
    expect_error(tmp_path, "slots", slots=value)


def test_slots_one_accepted(tmp_path):
    assert load_with(tmp_path, slots=1).N == 1


@pytest.mark.parametrize("field, value", [("noise_psd_dbm_per_hz", 10.0), ("gain_1m_db", 3.0)])
def test_radio_values_out_of_range(tmp_path, field, value):
    expect_error(tmp_path, field, **{field: value})


def test_slot_above_bound_rejected(tmp_path):
    msg = expect_error(tmp_path, "slot_s", slot_s=0.5)
    assert "allow_slot_above_bound" in msg


def test_slot_above_bound_accepted_when_allowed(tmp_path):
    sc = load_with(tmp_path, slot_s=0.5, allow_slot_above_bound=True)
    assert sc.slot_s == 0.5 and sc.allow_slot_above_bound


@pytest.mark.parametrize("field", REQUIRED)
def test_missing_field(tmp_path, field):
    msg = expect_error(tmp_path, field, **{field: ...})
    assert "missing" in msg


def test_unknown_field(tmp_path):
    msg = expect_error(tmp_path, "max_speed", max_speed=3.0)
    assert "not a scenario field" in msg


def test_missing_table(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[other]\nx = 1\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"\[scenario\]"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match=r"\[scenario\]"):
        scenario_from_dict(5)


def _one_line_file_error(path, needle: str) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert str(path) in msg and needle in msg, msg


def test_invalid_toml(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[scenario]\nname = \"x\nslots = = 3\n", encoding="utf-8")
    _one_line_file_error(path, "invalid TOML")


def test_empty_file(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_bytes(b"")
    _one_line_file_error(path, "[scenario]")


def test_non_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(SEED_K4.read_bytes().replace(b'"seed-k4"', b'"seed-k4 \xe9\xff"'))
    _one_line_file_error(path, "UTF-8")


def test_missing_file(tmp_path):
    _one_line_file_error(tmp_path / "nope.toml", "cannot be read")


@pytest.mark.parametrize("field, value", [("h_min_m", math.nan), ("v_level_mps", math.inf),
                                          ("p_max_w", -math.inf), ("slot_s", math.nan)])
def test_non_finite_scalar(tmp_path, field, value):
    msg = expect_error(tmp_path, field, **{field: value})
    assert "finite" in msg


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_coordinate(tmp_path, value):
    bss = [list(r) for r in SEED_TABLE["bs_m"]]
    bss[2][0] = value
    msg = expect_error(tmp_path, "bs_m' row 3", bs_m=bss)
    assert "finite" in msg


def test_constructor_validates_too():
    with pytest.raises(ScenarioError, match="'d_min_m'"):
        tiny(d_min_m=0.0)
    with pytest.raises(ScenarioError, match="'slots'"):
        tiny(N=0)
    with pytest.raises(ScenarioError, match=r"'uav_start_m' row 1 \(UAV 1\)"):
        tiny(uav_start_m=np.zeros((2, 2)))
    assert tiny(uav_start_m=np.array([[0.0, 0.0, 150.0], [50.0, 0.0, 150.0]])).K == 2


# ---- round trip --------------------------------------------------------------------------------

@st.composite
def scenarios(draw) -> Scenario:
    """Valid scenarios by construction: starts on a line >= d_min apart inside the band, BSs on
    the ground, slot_s default, within the bound, or (with the flag) above it."""
    K = draw(st.integers(1, 5))
    d_min = draw(st.floats(1.0, 100.0))
    h_min = draw(st.floats(0.0, 500.0))
    h_max = h_min + draw(st.floats(1.0, 500.0))
    v_l, v_a, v_d = (draw(st.floats(0.1, 100.0)) for _ in range(3))
    gaps = draw(st.lists(st.floats(0.0, 100.0), min_size=K, max_size=K))
    xs = np.cumsum([d_min + g for g in gaps])
    zs = [h_min + draw(st.floats(0.0, 1.0)) * (h_max - h_min) for _ in range(K)]
    starts = [[float(x), draw(st.floats(-1e3, 1e3)), z] for x, z in zip(xs, zs)]
    bss = [[draw(st.floats(-1e4, 1e4)), draw(st.floats(-1e4, 1e4)), h_min - draw(st.floats(1.0, 50.0))]
           for _ in range(K)]
    bound = slot_bound_s(d_min, v_l, v_a, v_d)
    mode = draw(st.sampled_from(["default", "within", "above"]))
    slot = {"default": None, "within": bound * draw(st.floats(1e-3, 1.0)),
            "above": bound * draw(st.floats(1.0, 10.0))}[mode]
    name = "s" + draw(st.text(max_size=20)).replace("\n", " ")
    return Scenario(
        name=name, slots=draw(st.integers(1, 1000)), slot_s=slot, h_min_m=h_min, h_max_m=h_max,
        v_level_mps=v_l, v_ascend_mps=v_a, v_descend_mps=v_d, d_min_m=d_min,
        p_max_w=draw(st.floats(1e-3, 100.0)), bandwidth_hz=draw(st.floats(1e3, 1e9)),
        noise_psd_dbm_per_hz=draw(st.floats(-200.0, -100.0)), gain_1m_db=draw(st.floats(-100.0, -10.0)),
        uav_start_m=starts, bs_m=bss, allow_slot_above_bound=(mode == "above"),
    )


@pytest.mark.filterwarnings("ignore::tpc.core.errors.ScenarioWarning")  # drawn values: a unit slip is legal
@given(scenarios())
@example(seed_k4())
@example(tiny(name='quote " back\\slash \t tab \r cr \x01 ctl \x7f del \u00e9'))
def test_toml_round_trip(tmp_path_factory, sc):
    """Property: to_toml() then load_scenario() gives an equal scenario with identical TOML."""
    path = tmp_path_factory.mktemp("rt") / "s.toml"
    path.write_text(sc.to_toml(), encoding="utf-8")
    back = load_scenario(path)
    assert back == sc
    assert back.to_toml() == sc.to_toml()
    assert back.name == sc.name
    assert back.slot_s == sc.slot_s
    np.testing.assert_array_equal(back.uav_start_m, sc.uav_start_m)


def test_equal_scenarios_hash_equal():
    a, b = seed_k4(), seed_k4()
    assert a == b and hash(a) == hash(b)
    assert len({a, b}) == 1
    assert a != a.replace(slots=10)
    signed_zero = tiny(uav_start_m=[[-0.0, 0.0, 150.0], [100.0, 0.0, 150.0]])
    assert signed_zero == tiny() and hash(signed_zero) == hash(tiny())


# ---- the other tables of a scenario file (issue 13 items 1 and 10) -------------------------------

def test_settings_table_is_read_and_validated(tmp_path):
    path = write_table(tmp_path, SEED_TABLE, "\n[settings]\nsca_max_iter = 1\nextrapolate = false\n")
    sc, table = read_scenario_file(path)
    assert sc == seed_k4() and table == {"sca_max_iter": 1, "extrapolate": False}
    assert load_scenario(path) == sc
    assert read_scenario_file(SEED_K4)[1] == {}


@pytest.mark.parametrize("extra, needle", [
    ("[settings]\nsca_max_iter = 0\n", "[settings]: setting 'sca_max_iter' = 0"),
    ("[settings]\nsca_max_iter = 2.5\n", "setting 'sca_max_iter' = 2.5: must be an integer"),
    ("[settings]\nwarp = 1\n", "setting 'warp' is not a setting"),
    ("[setings]\nsca_max_iter = 1\n", "table 'setings' is not part of a scenario file"),
    ("[scenarios]\nname = 'x'\n", "table 'scenarios' is not part of a scenario file"),
])
def test_bad_settings_and_unknown_tables_are_one_line(tmp_path, extra, needle):
    _one_line_file_error(write_table(tmp_path, SEED_TABLE, "\n" + extra), needle)


def test_top_level_key_is_refused(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('slots = 3\n' + SEED_K4.read_text(encoding="utf-8"), encoding="utf-8")
    _one_line_file_error(path, "top-level key 'slots' is not part of a scenario file")


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    """Issue 13 item 10: a BOM (Notepad's UTF-8) used to give "Invalid statement (line 1, column 1)"."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + SEED_K4.read_bytes())
    assert load_scenario(path) == seed_k4()


# ---- messages (issue 27, item 4) ------------------------------------------------------------------

@pytest.mark.parametrize("rename, value, needle", [
    ("slots", 201, "scenario field 'slot' = 201: is not a scenario field; did you mean 'slots'?"),
    ("p_max_w", 30.0, "scenario field 'p_max_dbm' = 30.0: is not a scenario field; did you mean 'p_max_w'?"),
])
def test_an_unknown_field_names_the_file_and_the_nearest_known_name(tmp_path, rename, value, needle):
    """The docs promise "one line naming the file, the field, the value and the rule"; a field
    error named no file, and a misspelt field got the whole list but no suggestion."""
    new = {"slots": "slot", "p_max_w": "p_max_dbm"}[rename]
    table = {(new if k == rename else k): (value if k == rename else v) for k, v in SEED_TABLE.items()}
    path = write_table(tmp_path, table)
    _one_line_file_error(path, needle)
    with pytest.raises(ScenarioError, match=f"^scenario file '{path}': "):
        load_scenario(path)


def test_a_broken_rule_names_the_file(tmp_path):
    path = write_table(tmp_path, {**SEED_TABLE, "d_min_m": -1.0})
    _one_line_file_error(path, "scenario field 'd_min_m' = -1.0: must be > 0")


@pytest.mark.parametrize("extra, needle", [
    ("[setings]\nsca_max_iter = 1\n", "did you mean 'settings'?"),
    ("[settings]\nsca_max_iters = 1\n", "setting 'sca_max_iters' is not a setting; did you mean 'sca_max_iter'?"),
    ("[objective]\nkinds = 'max-min'\n", "objective.kinds: unknown field; did you mean 'kind'?"),
])
def test_misspelt_tables_and_settings_get_a_suggestion(tmp_path, extra, needle):
    _one_line_file_error(write_table(tmp_path, SEED_TABLE, "\n" + extra), needle)


@pytest.mark.parametrize("field, value, needle", [
    ("bandwidth_hz", 10.0, "'bandwidth_hz' = 10.0 is below 1000 Hz"),
    ("p_max_w", 30.0, "'p_max_w' = 30.0 is 10 W or more"),
])
def test_a_plausible_unit_slip_is_a_warning_not_an_error(tmp_path, field, value, needle):
    """``bandwidth_hz = 10`` (meant MHz) solved to ~90 dB SNR silently, ``p_max_w = 30`` (meant
    dBm) is a legal 30 W: both load, with one ScenarioWarning naming the file and the field."""
    import warnings

    from tpc.core.errors import ScenarioWarning
    from tpc.model.scenario import UNIT_SLIP_BANDWIDTH_HZ, UNIT_SLIP_P_MAX_W

    path = write_table(tmp_path, {**SEED_TABLE, field: value})
    with pytest.warns(ScenarioWarning) as caught:
        sc = load_scenario(path)
    assert getattr(sc, field) == value
    (warning,) = caught
    text = str(warning.message)
    assert needle in text and str(path) in text and "\n" not in text, text
    with warnings.catch_warnings():  # the seed's own values, and the thresholds themselves, are quiet
        warnings.simplefilter("error", ScenarioWarning)
        load_scenario(SEED_K4)
        load_scenario(write_table(tmp_path, {**SEED_TABLE, "bandwidth_hz": UNIT_SLIP_BANDWIDTH_HZ,
                                             "p_max_w": UNIT_SLIP_P_MAX_W * 0.999}))
