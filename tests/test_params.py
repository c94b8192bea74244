"""Parameters: the embedded defaults are the paper's, every bad input is rejected in one line.

The expected numbers below are typed from the paper (Table 1, Section 3.3, Section 4.4) on purpose:
they are the independent check of ``analysis/config/data/paper_n2.toml`` and ``paper_n3.toml``.
"""

from __future__ import annotations

import math
import typing
from dataclasses import FrozenInstanceError, fields

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from analysis.config.params import MAX_STEPS, Config, config_reference, load_config

from analysis.errors import ConfigError

# --- helpers ----------------------------------------------------------------------------------


def _sections() -> dict[str, type]:
    """Section name -> dataclass, read from the public ``Config`` annotations."""
    hints = typing.get_type_hints(Config)
    return {f.name: hints[f.name] for f in fields(Config)}


def _numeric_fields() -> list[tuple[str, str, dict]]:
    """(section, field, metadata) of every numeric (float or int, scalar or per-trailer) field."""
    out = []
    for sec, cls in _sections().items():
        for f in fields(cls):
            if f.metadata["kind"] in (float, int):
                out.append((sec, f.name, dict(f.metadata)))
    return out


NUMERIC = _numeric_fields()
NUMERIC_IDS = [f"{s}.{n}" for s, n, _ in NUMERIC]


def assert_one_line(exc: ConfigError, *needles: str) -> str:
    msg = str(exc)
    assert msg and "\n" not in msg and "\r" not in msg, f"not one line: {msg!r}"
    for n in needles:
        assert n in msg, f"{n!r} not in {msg!r}"
    return msg


def rejects(overrides: dict, *needles: str) -> str:
    with pytest.raises(ConfigError) as ei:
        load_config().with_overrides(overrides)
    return assert_one_line(ei.value, *needles)


def write(tmp_path, text: str, name: str = "cfg.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# --- embedded defaults ------------------------------------------------------------------------


def test_default_is_table1_and_section33_gains():
    cfg = load_config()
    assert cfg.N == 2
    assert cfg.vehicle.L0_m == 2.65
    assert cfg.vehicle.L_m == (2.5, 2.5)
    assert cfg.run.v0_m_s == -0.40 and cfg.run.reverse is True
    assert cfg.run.dt_s == 0.02
    assert cfg.limits.delta_max_deg == 35.0
    assert cfg.limits.delta_rate_max_deg_s == 110.0
    assert cfg.limits.psi_cmd_max_deg == (70.0, 70.0)
    assert cfg.limits.psi_jackknife_deg == 90.0
    assert cfg.run.c_succ_pct == 99.5
    assert cfg.run.t_max_s == 1300.0  # Table 1: "path-dependent, up to 1300 s"
    g = cfg.bsrvh
    assert (g.K_ct, g.K_soft, g.K_head) == (1.0, 0.5, 1.0)
    assert g.K_psi == (2.0, 1.0)  # K_psi1 = 2, K_psi2 = 1 (Section 3.3)


def test_explicit_trailers_2_is_the_same_default():
    assert load_config(trailers=2) == load_config()


def test_n3_preset_section_44():
    cfg = load_config(trailers=3)
    assert cfg.N == 3
    assert cfg.vehicle.L_m == (2.5, 2.5, 2.5)  # L3 = 2.50 m
    assert cfg.run.v0_m_s == -0.25
    # every other limit as in Table 1
    base = load_config()
    assert cfg.vehicle.L0_m == base.vehicle.L0_m
    assert cfg.run.dt_s == base.run.dt_s
    assert cfg.limits.delta_max_deg == base.limits.delta_max_deg
    assert cfg.limits.delta_rate_max_deg_s == base.limits.delta_rate_max_deg_s
    assert cfg.limits.psi_cmd_max_deg == (70.0, 70.0, 70.0)
    assert len(cfg.bsrvh.K_psi) == 3


def test_user_file_with_three_lengths_selects_n3_preset(tmp_path):
    p = write(tmp_path, "[vehicle]\nL_m = [2.5, 2.5, 2.5]\n")
    cfg = load_config(p)
    assert cfg.N == 3 and cfg.run.v0_m_s == -0.25


def test_partial_override_keeps_other_defaults(tmp_path):
    cfg = load_config(write(tmp_path, "[bsrvh]\nK_head = 3.0\n"))
    assert cfg.bsrvh.K_head == 3.0
    assert cfg.with_overrides({"bsrvh": {"K_head": 1.0}}) == load_config()


def test_config_is_frozen():
    cfg = load_config()
    with pytest.raises(FrozenInstanceError):
        cfg.run.dt_s = 1.0  # type: ignore[misc]


def test_config_reference_lists_every_field():
    ref = config_reference()
    keys = [r["key"] for r in ref]
    want = [f"{sec}.{f.name}" for sec, cls in _sections().items() for f in fields(cls)]
    assert keys == want
    for r in ref:
        assert set(r) == {"key", "unit", "allowed", "meaning"}
        assert r["unit"] and r["allowed"] and r["meaning"], r


def test_to_dict_matches_dataclass_fields():
    d = load_config().to_dict()
    assert list(d) == list(_sections())
    for sec, cls in _sections().items():
        assert list(d[sec]) == [f.name for f in fields(cls)]


# --- rejected inputs --------------------------------------------------------------------------


@pytest.mark.parametrize("overrides, needles", [
    ({"run": {"dt": 0.02}}, ["run.dt", "unknown key", "dt_s"]),
    ({"vehicle": {"L3_m": 2.5}}, ["vehicle.L3_m", "unknown key"]),
    ({"gains": {"K_ct": 1.0}}, ["[gains]", "unknown section", "bsrvh"]),
    ({"K_ct": 1.0}, ["K_ct", "top-level"]),
    ({"run": 1.0}, ["run", "sections"]),
    ({"run": {"dt_s": {"x": 1}}}, ["run.dt_s"]),
], ids=["key", "vehicle-key", "section", "top-level-key", "section-as-value", "table-as-value"])
def test_unknown_keys_and_sections(overrides, needles):
    rejects(overrides, *needles)


@pytest.mark.parametrize("overrides, needles", [
    ({"run": {"dt_s": "0.02"}}, ["run.dt_s", "(0, 1] s"]),
    ({"run": {"dt_s": True}}, ["run.dt_s", "(0, 1] s"]),
    ({"bsrvh": {"K_ct": False}}, ["bsrvh.K_ct", "(0, 1000] 1/s"]),
    ({"vehicle": {"L_m": [2.5, "2.5"]}}, ["vehicle.L_m[1]", "(0, 100] m"]),
    ({"vehicle": {"L_m": [2.5, True]}}, ["vehicle.L_m[1]", "(0, 100] m"]),
    ({"vehicle": {"L_m": 2.5}}, ["vehicle.L_m", "(0, 100] m"]),
    ({"bsrvh": {"K_psi": 1.0}}, ["bsrvh.K_psi", "list"]),
    ({"run": {"window_points": 2.5}}, ["run.window_points", "integer", "[2, 100000]"]),
    ({"run": {"window_points": True}}, ["run.window_points", "integer"]),
    ({"run": {"reverse": 1}}, ["run.reverse", "true or false"]),
    ({"run": {"reverse": "yes"}}, ["run.reverse", "true or false"]),
], ids=["str-for-float", "bool-for-float", "bool-for-gain", "str-in-list", "bool-in-list", "scalar-for-list",
        "scalar-for-gain-list", "float-for-int", "bool-for-int", "int-for-bool", "str-for-bool"])
def test_wrong_types(overrides, needles):
    rejects(overrides, *needles)


@pytest.mark.parametrize("overrides, needles", [
    ({"vehicle": {"L0_m": 0.0}}, ["vehicle.L0_m", "(0, 100] m"]),
    ({"vehicle": {"L0_m": -2.65}}, ["vehicle.L0_m", "(0, 100] m"]),
    ({"vehicle": {"L_m": [2.5, 0.0]}}, ["vehicle.L_m[1]", "(0, 100] m"]),
    ({"vehicle": {"L_m": [-1.0, 2.5]}}, ["vehicle.L_m[0]", "(0, 100] m"]),
    ({"bsrvh": {"K_ct": 0.0}}, ["bsrvh.K_ct", "(0, 1000]"]),
    ({"bsrvh": {"K_soft": -0.5}}, ["bsrvh.K_soft", "(0, 1000]"]),
    ({"bsrvh": {"K_head": 0}}, ["bsrvh.K_head", "(0, 1000]"]),
    ({"bsrvh": {"K_psi": [2.0, 0.0]}}, ["bsrvh.K_psi[1]", "(0, 1000]"]),
    ({"bsrvh": {"K_psi": [-2.0, 1.0]}}, ["bsrvh.K_psi[0]", "(0, 1000]"]),
    ({"limits": {"psi_cmd_max_deg": [90.0, 70.0]}}, ["limits.psi_cmd_max_deg[0]", "(0, 90) deg"]),
    ({"limits": {"psi_cmd_max_deg": [70.0, 95.0]}}, ["limits.psi_cmd_max_deg[1]", "(0, 90) deg"]),
    ({"limits": {"delta_max_deg": 90.0}}, ["limits.delta_max_deg", "(0, 90) deg"]),
    ({"run": {"dt_s": 0.0}}, ["run.dt_s", "(0, 1] s"]),
    ({"run": {"dt_s": -0.02}}, ["run.dt_s", "(0, 1] s"]),
], ids=["L0-zero", "L0-negative", "L2-zero", "L1-negative", "Kct-zero", "Ksoft-negative", "Khead-zero",
        "Kpsi2-zero", "Kpsi1-negative", "psi1max-90", "psi2max-95", "deltamax-90", "dt-zero", "dt-negative"])
def test_out_of_range(overrides, needles):
    rejects(overrides, *needles)


@pytest.mark.parametrize("v0", [0.0, 0, -0.0])
def test_v0_zero(v0):
    rejects({"run": {"v0_m_s": v0}}, "run.v0_m_s", "nonzero")


def test_v0_positive_when_reversing():
    rejects({"run": {"v0_m_s": 0.4}}, "run.v0_m_s", "[-20, 0) m/s", "reverse")


def test_v0_negative_when_driving_forward():
    rejects({"run": {"v0_m_s": -0.4, "reverse": False}}, "run.v0_m_s", "(0, 20] m/s")
    assert load_config().with_overrides({"run": {"v0_m_s": 0.4, "reverse": False}}).run.reverse is False


def test_psi_cmd_max_must_stay_below_jackknife_threshold():
    rejects({"limits": {"psi_jackknife_deg": 60.0}}, "limits.psi_cmd_max_deg", "limits.psi_jackknife_deg")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", [("run", "dt_s"), ("vehicle", "L0_m"), ("bsrvh", "K_ct"), ("run", "v0_m_s")])
def test_nan_and_inf(where, value):
    sec, key = where
    rejects({sec: {key: value}}, f"{sec}.{key}", "finite")


def test_nan_in_list():
    rejects({"vehicle": {"L_m": [2.5, math.nan]}}, "vehicle.L_m[1]", "finite")


def test_nan_and_inf_in_toml_file(tmp_path):
    for text, needle in [("[run]\ndt_s = nan\n", "run.dt_s"), ("[vehicle]\nL0_m = inf\n", "vehicle.L0_m"),
                         ("[bsrvh]\nK_psi = [2.0, -inf]\n", "bsrvh.K_psi[1]")]:
        with pytest.raises(ConfigError) as ei:
            load_config(write(tmp_path, text))
        assert_one_line(ei.value, needle, "finite")


@pytest.mark.parametrize("overrides, field", [
    ({"bsrvh": {"K_psi": [2.0, 1.0, 1.0]}}, "bsrvh.K_psi"),
    ({"limits": {"psi_cmd_max_deg": [70.0]}}, "limits.psi_cmd_max_deg"),
    ({"vehicle": {"L_m": [2.5, 2.5, 2.5]}}, "vehicle.hitch_offsets_m"),  # lists now 2 vs N = 3 (first in order)
], ids=["gains-3-for-N2", "limits-1-for-N2", "lengths-3-limits-2"])
def test_list_length_must_match_N(overrides, field):
    msg = rejects(overrides, field, "entries", "N = ")
    assert "needs" in msg


def test_empty_length_list():
    rejects({"vehicle": {"L_m": []}}, "vehicle.L_m", "non-empty")


def test_malformed_toml_file(tmp_path):
    p = write(tmp_path, "[run]\ndt_s = \nv0_m_s = -0.4\n")
    with pytest.raises(ConfigError) as ei:
        load_config(p)
    assert_one_line(ei.value, "--config", str(p), "malformed TOML")


def test_toml_unclosed_table_header(tmp_path):
    with pytest.raises(ConfigError) as ei:
        load_config(write(tmp_path, "[run\n"))
    assert_one_line(ei.value, "malformed TOML")


def test_missing_file(tmp_path):
    p = tmp_path / "nope.toml"
    with pytest.raises(ConfigError) as ei:
        load_config(p)
    assert_one_line(ei.value, "--config", str(p), "cannot read")


def test_unreadable_file_is_a_directory(tmp_path):
    with pytest.raises(ConfigError) as ei:
        load_config(tmp_path)
    assert_one_line(ei.value, "--config", "cannot read")


def test_non_utf8_file(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes(b"# caf\xe9\n[run]\ndt_s = 0.02\n")
    with pytest.raises(ConfigError) as ei:
        load_config(p)
    assert_one_line(ei.value, "--config", "UTF-8")


def test_unknown_key_in_file(tmp_path):
    with pytest.raises(ConfigError) as ei:
        load_config(write(tmp_path, "[limits]\ndelta_max = 35.0\n"))
    assert_one_line(ei.value, "limits.delta_max", "unknown key")


@pytest.mark.parametrize("trailers", [0, -1, 21, True, 2.0, "2"])
def test_trailers_argument_type_and_range(trailers):
    with pytest.raises(ConfigError) as ei:
        load_config(trailers=trailers)
    assert_one_line(ei.value, "--trailers", "[1, 20]")


def test_trailers_without_embedded_default():
    with pytest.raises(ConfigError) as ei:
        load_config(trailers=4)
    assert_one_line(ei.value, "--trailers 4", "--config")


def complete_toml(N: int, base: int = 2) -> str:
    """A complete TOML for N trailers: the N = ``base`` default with every per-body list resized
    to N (+1) entries by repeating its last value (works for every per-trailer field, present and future)."""
    cfg = load_config(trailers=base)
    d = cfg.to_dict()
    for sec, cls in _sections().items():
        for f in fields(cls):
            pb = f.metadata["per_body"]
            if pb is not None:
                v = d[sec][f.name]
                d[sec][f.name] = (v + [v[-1]] * (N + pb))[: N + pb]
    return dict_to_toml(d)


def dict_to_toml(d: dict) -> str:
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)

    out = []
    for sec, table in d.items():
        out.append(f"[{sec}]")
        out += [f"{k} = {val(v)}" for k, v in table.items()]
    return "\n".join(out) + "\n"


def test_trailers_4_with_complete_config(tmp_path):
    p = write(tmp_path, complete_toml(4))
    assert load_config(p, trailers=4).N == 4
    assert load_config(p).N == 4


def test_trailers_1_with_complete_config(tmp_path):
    assert load_config(write(tmp_path, complete_toml(1)), trailers=1).N == 1


def test_trailers_mismatch_with_complete_config(tmp_path):
    p = write(tmp_path, complete_toml(3, base=2))  # N = 2 values, lists of 3
    with pytest.raises(ConfigError) as ei:
        load_config(p, trailers=2)
    assert_one_line(ei.value, "--trailers 2", "vehicle.L_m")


@pytest.mark.parametrize("lengths, trailers", [("[2.5, 2.5, 2.5]", 2), ("[2.5, 2.5]", 3)])
def test_trailers_mismatch_with_lengths_only_names_trailers(tmp_path, lengths, trailers):
    p = write(tmp_path, f"[vehicle]\nL_m = {lengths}\n")
    with pytest.raises(ConfigError) as ei:
        load_config(p, trailers=trailers)
    assert_one_line(ei.value, f"--trailers {trailers}")


def test_trailers_mismatch_with_lengths_only_is_still_rejected(tmp_path):
    """Whatever the message, the mismatch never loads."""
    for lengths, trailers in [("[2.5, 2.5, 2.5]", 2), ("[2.5, 2.5]", 3)]:
        with pytest.raises(ConfigError) as ei:
            load_config(write(tmp_path, f"[vehicle]\nL_m = {lengths}\n"), trailers=trailers)
        assert_one_line(ei.value)


# --- property tests ---------------------------------------------------------------------------


def _in_range(md: dict) -> st.SearchStrategy:
    lo, hi = md["lo"], md["hi"]
    if md["kind"] is int:
        return st.integers(min_value=int(lo) + md["lo_open"], max_value=int(hi) - md["hi_open"])
    floats = st.floats(min_value=lo, max_value=hi, exclude_min=md["lo_open"], exclude_max=md["hi_open"],
                       allow_nan=False, allow_infinity=False)
    # a TOML integer is accepted for a float field too
    ints = st.integers(min_value=int(math.ceil(lo)), max_value=int(math.floor(hi))).filter(
        lambda v: not ((md["lo_open"] and v == lo) or (md["hi_open"] and v == hi)))
    return st.one_of(floats, ints)


def _out_of_range(md: dict) -> st.SearchStrategy:
    lo, hi = md["lo"], md["hi"]
    below = st.floats(max_value=lo, exclude_max=not md["lo_open"], allow_nan=False, allow_infinity=False)
    above = st.floats(min_value=hi, exclude_min=not md["hi_open"], allow_nan=False, allow_infinity=False)
    bad = [below, above, st.sampled_from([math.nan, math.inf, -math.inf])]
    if md["kind"] is int:
        bad = [st.integers(max_value=int(lo) - 1), st.integers(min_value=int(hi) + 1),
               st.floats(min_value=lo, max_value=hi).filter(lambda v: not float(v).is_integer())]
    return st.one_of(*bad)


def _cross_field_ok(base: Config, sec: str, name: str, value) -> bool:
    """The documented cross-field rules that a value inside its own range may still break."""
    if (sec, name) == ("run", "v0_m_s"):
        return value < 0 if base.run.reverse else value > 0
    if (sec, name) == ("limits", "psi_jackknife_deg"):
        return value > max(base.limits.psi_cmd_max_deg)
    if (sec, name) == ("lookahead", "lambda_min"):
        return value <= base.lookahead.lambda_max
    if (sec, name) == ("lookahead", "lambda_max"):
        return value >= base.lookahead.lambda_min
    if (sec, name) == ("actuator", "steering_lag_s"):
        return value == 0.0 or value >= base.run.dt_s
    if (sec, name) == ("actuator", "steering_delay_s"):
        steps = value / base.run.dt_s
        return abs(steps - round(steps)) <= 1e-6 * max(1.0, steps)
    if (sec, name) == ("run", "dt_s"):
        return (base.actuator.steering_lag_s == 0.0 or value <= base.actuator.steering_lag_s) and \
            base.run.t_max_s / value <= MAX_STEPS
    if (sec, name) == ("run", "t_max_s"):
        return value / base.run.dt_s <= MAX_STEPS
    return True


def test_hitch_offset_must_be_shorter_than_the_trailer():
    """|a_i| >= L_i would put the hitch beyond the trailer axle (the law's 1 + a cos psi / L could vanish)."""
    base = load_config()
    with pytest.raises(ConfigError, match=r"vehicle\.hitch_offsets_m\[1\] = -2\.5: must be in \(-L, L\) = \(-2\.5, 2\.5\) m"):
        base.with_overrides({"vehicle": {"hitch_offsets_m": [0.3, -2.5]}})
    assert base.with_overrides({"vehicle": {"hitch_offsets_m": [0.3, -2.4]}}).vehicle.hitch_offsets_m == (0.3, -2.4)


def test_steering_delay_must_be_whole_steps():
    base = load_config()
    with pytest.raises(ConfigError, match=r"actuator\.steering_delay_s = 0\.03: must be a whole number of run\.dt_s"):
        base.with_overrides({"actuator": {"steering_delay_s": 0.03}})
    assert base.with_overrides({"actuator": {"steering_delay_s": 0.06}}).actuator.steering_delay_s == 0.06


def test_steering_lag_shorter_than_the_step_is_rejected():
    """0 < tau < dt would overshoot in the Euler map (alpha = dt / tau > 1): one line naming the field and range."""
    base = load_config()
    with pytest.raises(ConfigError, match=r"actuator\.steering_lag_s = 0\.01: must be 0 \(no lag\) or in \[run\.dt_s = 0\.02, 10\] s"):
        base.with_overrides({"actuator": {"steering_lag_s": 0.01}})
    assert base.with_overrides({"actuator": {"steering_lag_s": 0.02}}).actuator.steering_lag_s == 0.02


@st.composite
def valid_override(draw):
    sec, name, md = draw(st.sampled_from(NUMERIC))
    base = load_config()
    if md["per_body"] is not None:
        value = [draw(_in_range(md)) for _ in range(base.N + md["per_body"])]
        if (sec, name) == ("limits", "psi_cmd_max_deg"):
            assume(max(value) < base.limits.psi_jackknife_deg)
        if (sec, name) == ("vehicle", "hitch_offsets_m"):
            assume(all(abs(a) < L for a, L in zip(value, base.vehicle.L_m)))
    else:
        value = draw(_in_range(md))
        assume(_cross_field_ok(base, sec, name, value))
    return sec, name, value


@st.composite
def invalid_override(draw):
    sec, name, md = draw(st.sampled_from(NUMERIC))
    base = load_config()
    bad = draw(_out_of_range(md))
    if md["per_body"] is not None:
        n = base.N + md["per_body"]
        k = draw(st.integers(0, n - 1))
        value = list(getattr(getattr(base, sec), name))
        value[k] = bad
        return sec, name, value, f"{sec}.{name}[{k}]"
    return sec, name, bad, f"{sec}.{name}"


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ov=valid_override())
def test_property_valid_override_loads_and_round_trips(tmp_path, ov):
    sec, name, value = ov
    cfg = load_config().with_overrides({sec: {name: value}})
    got = getattr(getattr(cfg, sec), name)
    if isinstance(value, list):
        assert got == tuple(value)
    else:
        assert got == value
    p = tmp_path / "roundtrip.toml"
    p.write_text(cfg.to_toml(), encoding="utf-8")
    again = load_config(p)
    assert again == cfg
    assert again.to_dict() == cfg.to_dict()


@settings(max_examples=300, deadline=None)
@given(ov=invalid_override())
def test_property_out_of_range_is_rejected_naming_the_field(ov):
    sec, name, value, where = ov
    with pytest.raises(ConfigError) as ei:
        load_config().with_overrides({sec: {name: value}})
    assert_one_line(ei.value, where, f"{sec}.{name}")


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ov=invalid_override())
def test_property_out_of_range_in_file_is_rejected(tmp_path, ov):
    sec, name, value, where = ov
    d = load_config().to_dict()
    d[sec][name] = value
    p = tmp_path / "bad.toml"
    p.write_text(dict_to_toml(d), encoding="utf-8")
    with pytest.raises(ConfigError) as ei:
        load_config(p)
    assert_one_line(ei.value, where)
