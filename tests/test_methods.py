"""Method settings (analysis/config/methods.py): frozen, validated, one-line errors naming field and range."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.cli import main
from analysis.config.methods import (CrossCheckSettings, ParetoSettings, PathDimensions, ProofSettings, ROASettings,
                                     TuneSettings, RobustnessSettings, BifurcationSettings, method_settings_reference)
from analysis.config.params import _range_text
from analysis.errors import ConfigError
from test_params import assert_one_line

CLASSES = {"roa": ROASettings, "crosscheck": CrossCheckSettings, "paths": PathDimensions, "tune": TuneSettings,
           "proof": ProofSettings, "pareto": ParetoSettings, "robustness": RobustnessSettings,
           "bifurcation": BifurcationSettings}
#: Numeric fields (range-checked); TuneSettings.rmse_stat and ProofSettings.lyapunov are choices.
FIELDS = [(prefix, cls, f) for prefix, cls in CLASSES.items() for f in dataclasses.fields(cls)
          if "choices" not in f.metadata]
FIELD_IDS = [f"{prefix}.{f.name}" for prefix, cls in CLASSES.items() for f in dataclasses.fields(cls)]


@st.composite
def out_of_range(draw):
    """(class, prefix, field name, bad value): below lo, above hi, on an open end, NaN/inf, or a wrong type."""
    prefix, cls, f = draw(st.sampled_from(FIELDS))
    md = f.metadata
    lo, hi, is_int = md["lo"], md["hi"], md["kind"] is int
    choices = [st.just(math.nan), st.just(math.inf), st.just(-math.inf), st.just("1"), st.just(True)]
    if is_int:
        choices += [st.integers(max_value=int(lo) - 1, min_value=int(lo) - 10**6),
                    st.integers(min_value=int(hi) + 1, max_value=int(hi) + 10**6), st.just(float(lo))]
    else:
        choices += [st.floats(max_value=lo, min_value=lo - 1e6, exclude_max=not md["lo_open"]),
                    st.floats(min_value=hi, max_value=hi + 1e6, exclude_min=not md["hi_open"])]
    return cls, prefix, f.name, draw(st.one_of(*choices)), md


@settings(max_examples=300, deadline=None)
@given(case=out_of_range())
def test_property_out_of_range_is_rejected_in_one_line_naming_field_and_range(case):
    cls, prefix, name, value, md = case
    with pytest.raises(ConfigError) as ei:
        cls(**{name: value})
    assert_one_line(ei.value, f"{prefix}.{name} = ", _range_text(md))


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_property_in_range_values_are_accepted(data):
    prefix, cls, f = data.draw(st.sampled_from(FIELDS))
    md = f.metadata
    if md["kind"] is int:
        value = data.draw(st.integers(min_value=int(md["lo"]), max_value=int(md["hi"])))
    else:
        value = data.draw(st.floats(min_value=md["lo"], max_value=md["hi"], exclude_min=md["lo_open"],
                                    exclude_max=md["hi_open"]))
    try:
        obj = cls(**{f.name: value})
    except ConfigError as exc:  # only the documented cross-field rules may still reject an in-range value
        assert_one_line(exc)
        assert ("start_s_m" in str(exc) and cls is ROASettings) or ("clothoid_m" in str(exc) and cls is PathDimensions)
        return
    assert getattr(obj, f.name) == value


@pytest.mark.parametrize("cls", CLASSES.values(), ids=CLASSES.keys())
def test_defaults_are_accepted_and_frozen(cls):
    obj = cls()
    assert obj == cls(**{f.name: f.default for f in dataclasses.fields(cls)})
    name = dataclasses.fields(cls)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(obj, name, getattr(obj, name))


@pytest.mark.parametrize("prefix, cls, f", FIELDS, ids=[f"{p}.{f.name}" for p, _, f in FIELDS])
def test_every_field_documents_unit_and_range(prefix, cls, f):
    md = f.metadata
    assert md["unit"] and md["doc"] and md["lo"] is not None and md["hi"] is not None
    assert md["kind"] in (int, float)
    assert isinstance(f.default, md["kind"])


def test_replace_validates_again():
    with pytest.raises(ConfigError) as ei:
        dataclasses.replace(ROASettings(), verify_samples=10**8)
    assert_one_line(ei.value, "roa.verify_samples = 100000000", "[100, 1e+07] samples")


def test_float_fields_normalise_ints():
    assert PathDimensions(c_radius_m=20).c_radius_m == 20.0
    assert type(PathDimensions(c_radius_m=20).c_radius_m) is float


def test_cross_field_rules():
    with pytest.raises(ConfigError) as ei:
        ROASettings(path_length_m=1.0, start_s_m=2.0)
    assert_one_line(ei.value, "roa.start_s_m = 2.0", "roa.path_length_m")
    with pytest.raises(ConfigError) as ei:
        PathDimensions(clothoid_m=40.0)  # longer than the S-curve's 90 deg turn of R = 16.1 m (25.3 m)
    assert_one_line(ei.value, "paths.clothoid_m = 40.0", "s-curve")


def test_reference_rows_match_the_dataclasses():
    rows = method_settings_reference()
    assert [r["key"] for r in rows] == FIELD_IDS
    assert rows[0] == dict(key="roa.grid", cls="ROASettings", field="grid", default=21, unit="points",
                           allowed="[3, 201] points", meaning="points per side of each 2-D slice grid")


def test_user_guide_lists_every_method_setting_with_its_range():
    guide = (Path(__file__).resolve().parents[1] / "docs" / "user_guide.md").read_text(encoding="utf-8")
    section = guide[guide.index("### Method settings"):]
    for row in method_settings_reference():
        assert f"| `{row['cls']}.{row['field']}` | {row['allowed']} |" in section, row["key"]


def test_module_names_come_from_the_default_dimensions():
    import analysis.config.paths as P

    d = P.DEFAULT_DIMENSIONS
    assert d == PathDimensions()
    assert (P.S_RADIUS_M, P.C_RADIUS_M, P.F_RADIUS_M) == (d.s_radius_m, d.c_radius_m, d.f_radius_m)
    assert P.S_CLOTHOID_M == P.C_CLOTHOID_M == P.F_CLOTHOID_M == P.CLOTHOID_M == d.clothoid_m


def test_builtin_path_takes_dimensions():
    from analysis.config.paths import builtin_path

    base = builtin_path("circular", 0.05)
    longer = builtin_path("circular", 0.05, dataclasses.replace(PathDimensions(), c_lead_m=20.0))
    assert longer.length == pytest.approx(base.length + 10.0, abs=0.05)
    with pytest.raises(ConfigError):
        builtin_path("circular", 0.05, dims={"c_lead_m": 20.0})


def test_estimate_roa_keyword_overrides_are_validated_before_any_work():
    from analysis.config.params import load_config
    from analysis.roa.estimate import estimate_roa

    with pytest.raises(ConfigError) as ei:
        estimate_roa(load_config(), grid=100000, progress=False)
    assert_one_line(ei.value, "roa.grid = 100000", "[3, 201] points")
    with pytest.raises(ConfigError) as ei:
        estimate_roa(load_config(), settings=ROASettings(), samples=1, progress=False)
    assert_one_line(ei.value, "roa.samples = 1", "[2, 100000] states")


def test_crosscheck_rejects_a_settings_dict():
    from analysis.linear.crosscheck import modified_run_path

    from analysis.config.params import load_config

    with pytest.raises(ConfigError):
        modified_run_path(load_config(), 10.0, 0.0, settings={"arc_start_m": 1.0})


@pytest.mark.parametrize("argv, needle", [
    (["roa", "--grid", "100000", "--no-progress"], "roa.grid = 100000: must be an integer in [3, 201] points"),
    (["roa", "--samples", "1", "--no-progress"], "roa.samples = 1"),
    (["roa", "--seed", "-1", "--no-progress"], "roa.seed = -1"),
])
def test_cli_roa_out_of_range_exits_2_with_one_line(capsys, argv, needle):
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and needle in err, err


def test_tune_choice_and_overrides():
    with pytest.raises(ConfigError, match=r"^tune\.rmse_stat = 'median': choose max or mean$"):
        TuneSettings(rmse_stat="median")
    s = TuneSettings.with_overrides(budget=300, seed=None)
    assert (s.budget, s.seed) == (300, TuneSettings().seed)


def test_tune_budget_is_bounded_on_the_cli(capsys):
    """``tune --budget 1e12`` used to ask for 43 TiB; now one line, exit 2, before any work."""
    assert main(["tune", "--budget", "1000000000000", "--dask", "off", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["bsrvh: error: tune.budget = 1000000000000: must be an integer in [1, 100000] gain sets"]
