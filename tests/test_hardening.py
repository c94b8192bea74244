"""Bad inputs that once crashed or hung (issue: hardening), each now one line naming the field, exit 2.

Each case failed before its fix (measured on the tree before it): RecursionError, OverflowError,
MemoryError/hang on /dev/zero, and 100,000 trailers accepted into an 8 GiB allocation.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from analysis.cli import main


def _one_line_exit_2(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("bsrvh: error: ") and all(n in err[0] for n in needles), err[0]


def test_deeply_nested_toml(tmp_path, capsys):
    f = tmp_path / "deep.toml"
    f.write_text("[vehicle]\nL_m = " + "[" * 5000 + "]" * 5000 + "\n")
    _one_line_exit_2(capsys, ["simulate", "--path", "straight", "--config", str(f)], "nested too deeply")


def test_tiny_step_is_bounded_by_the_step_count(tmp_path, capsys):
    f = tmp_path / "tiny.toml"
    f.write_text("[run]\ndt_s = 1e-308\n")
    _one_line_exit_2(capsys, ["simulate", "--path", "straight", "--config", str(f)], "run.dt_s", "at most 1e+07")


def test_endless_config_file_is_not_read_whole(capsys):
    _one_line_exit_2(capsys, ["simulate", "--path", "straight", "--config", "/dev/zero"], "larger than 1024 KiB")


@pytest.mark.parametrize("n", [21, 200, 100_000])
def test_trailer_count_is_bounded(tmp_path, capsys, n):
    f = tmp_path / "many.toml"
    f.write_text("[vehicle]\nL_m = [" + ", ".join(["2.5"] * n) + "]\n")
    _one_line_exit_2(capsys, ["simulate", "--path", "straight", "--config", str(f)], "vehicle.L_m", "1 to 20 trailers")


def test_equilibrium_message_names_the_curvature_not_an_option(tmp_path, capsys):
    """``validate`` has no --curvature option; the message used to name one."""
    f = tmp_path / "long.toml"
    f.write_text("[vehicle]\nL0_m = 100\n")
    _one_line_exit_2(capsys, ["validate", "--config", str(f)], "curvature kappa = ", "no unsaturated equilibrium")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(["dt_s", "t_max_s", "v0_m_s", "path_ds_m", "window_points"]),
       st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**40, 10**40),
                 st.text(max_size=5), st.booleans()))
def test_fuzzed_run_values_never_give_a_traceback(tmp_path, capsys, key, value):
    """Generated [run] values through the parser: exit 0 (valid) or 2 with one line, never an exception."""
    import json

    f = tmp_path / "run.toml"
    lit = json.dumps(value) if not isinstance(value, float) else repr(value).replace("inf", "inf").replace("nan", "nan")
    f.write_text(f"[run]\n{key} = {lit}\n")
    from analysis.config.params import load_config
    from analysis.errors import ConfigError

    try:
        load_config(f)
    except ConfigError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize("toml, failing", [
    ("[limits]\ndelta_max_deg = 5.0\n", "hurwitz.circular.kappa_max_left"),  # was exit 2 naming --curvature
    ("[run]\nv0_m_s = -20.0\n", "hurwitz.straight"),  # was exit 2 blaming the default K_head
])
def test_a_failing_design_is_a_verdict_not_bad_input(tmp_path, capsys, toml, failing):
    """``check`` on a valid configuration that fails: exit 1 with the failing checks, never exit 2."""
    import json

    f = tmp_path / "design.toml"
    f.write_text(toml)
    assert main(["check", "--json", "--config", str(f)]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["passed"] is False and failing in {c["name"] for c in out["checks"] if not c["passed"]}


def test_check_json_has_no_nan_strings():
    from analysis.outputs import jsonable

    assert jsonable({"a": float("nan"), "b": [float("inf"), 1.0]}) == {"a": None, "b": [None, 1.0]}


@pytest.mark.slow
@pytest.mark.parametrize("banner, needle", [(False, "no Dask scheduler answered"), (True, "not a Dask scheduler")])
def test_dask_address_that_is_not_a_scheduler(capsys, banner, needle):
    """A loopback service that accepts and never answers (hung > 150 s before) or sends a banner (2.82 EiB)."""
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    port = srv.getsockname()[1]
    held = []

    def accept():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            held.append(c)
            if banner:
                c.sendall(b"SSH-2.0-OpenSSH_9.2\r\n" * 4)

    threading.Thread(target=accept, daemon=True).start()
    try:
        from analysis.studies.sweep import dask_client
        from analysis.errors import ConfigError

        with pytest.raises(ConfigError, match=needle):
            with dask_client(f"tcp://127.0.0.1:{port}", timeout_s=3.0):
                pass
    finally:
        srv.close()
        for c in held:
            c.close()
