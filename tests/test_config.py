"""Config tables, checks and TOML round trips."""

from __future__ import annotations

import json
import math

import pytest

from wormsim import ConfigError, Params, load_config, save_config
from wormsim.config import parse_override


def test_defaults_are_the_reference_scenario():
    p = Params()
    assert (p.body.N, p.body.m, p.joints.k, p.joints.b) == (20, 2.0, 500.0, 50.0)
    assert (p.drive.A, p.drive.omega, p.drive.theta, p.drive.c) == (1.3, 2.0, 5.25, 0.0)
    assert (p.body.L, p.run.g, p.ground.k_g, p.ground.b_g) == (0.1, 9.81, 1e5, 1e3)
    assert (p.ground.mu, p.ground.mu0, p.ground.v_eps, p.ground.friction) == (0.5, 0.6, 1e-3, "stickslip")
    assert (p.solver.alpha, p.solver.beta, p.drive.soft_start) == (10.0, 10.0, 1.0)
    assert (p.run.t_end, p.run.settling_time, p.solver.integrator) == (30.0, 10.0, "fast")
    assert (p.solver.dt, p.solver.order, p.solver.check) == (4e-3, 2, True)


def test_toml_round_trip(tmp_path):
    p = Params().updated({"body.N": 5, "body.m": [1.0, 2.0, 3.0, 2.0, 1.0], "ground.friction": "smooth"})
    path = tmp_path / "c.toml"
    save_config(p, path)
    assert load_config(path) == p
    assert load_config(path).body.masses() == (1.0, 2.0, 3.0, 2.0, 1.0)


def test_overrides_parse_toml_values_or_bare_strings():
    assert parse_override("drive.A=1.0") == ("drive.A", 1.0)
    assert parse_override("body.N = 7") == ("body.N", 7)
    assert parse_override("ground.friction=smooth") == ("ground.friction", "smooth")
    assert parse_override('ground.friction="smooth"') == ("ground.friction", "smooth")
    p = load_config(None, ["joints.k=100", "run.t_end=12"])
    assert p.joints.k == 100.0 and p.run.t_end == 12.0


def test_integer_values_are_accepted_for_floats_but_not_the_reverse():
    assert Params().updated({"joints.k": 100}).joints.k == 100.0
    with pytest.raises(ConfigError, match=r"body\.N = 20\.5: wrong type float"):
        Params().updated({"body.N": 20.5})


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("body.N", 1, r"body\.N = 1: must be an integer >= 2"),
        ("body.m", 0.0, r"body\.m = 0\.0: must be > 0"),
        ("body.m", [2.0, 2.0], r"body\.m: a list of masses must have N = 20 entries, got 2"),
        ("body.L", -0.1, r"body\.L = -0\.1: must be > 0"),
        ("ground.mu", -0.1, r"ground\.mu = -0\.1: must be >= 0"),
        ("ground.mu0", 0.4, r"ground\.mu0 = 0\.4: must be >= ground\.mu = 0\.5"),
        ("joints.k", -1.0, r"joints\.k = -1\.0: must be >= 0"),
        ("joints.b", -1.0, r"joints\.b = -1\.0: must be >= 0"),
        ("ground.k_g", 0.0, r"ground\.k_g = 0\.0: must be > 0"),
        ("run.t_end", 0.0, r"run\.t_end = 0\.0: must be > 0"),
        ("run.t_settle", 30.0, r"run\.t_settle = 30\.0: must be < run\.t_end = 30\.0"),
        ("drive.A", math.nan, r"drive\.A = nan: must be a finite number"),
        ("ground.k_g", math.inf, r"ground\.k_g = inf: must be a finite number"),
        ("joints.k", "stiff", r"joints\.k = 'stiff': wrong type str, expected a number"),
        ("ground.friction", "viscous", r"ground\.friction = 'viscous': must be one of stickslip, smooth"),
        ("solver.order", 3, r"solver\.order = 3: must be 1 or 2"),
        ("solver.order", 2.0, r"solver\.order = 2\.0: wrong type float"),
        ("joints.spring", 1.0, r"unknown key joints\.spring"),
        ("muscles.A", 1.0, r"unknown table \[muscles\]"),
    ],
)
def test_bad_values_are_refused_with_key_and_rule(key, value, message):
    with pytest.raises(ConfigError, match=message):
        Params().updated({key: value})


def test_sections_check_values_when_built_from_python_too():
    from wormsim import Body

    with pytest.raises(ConfigError, match=r"body\.N = 1"):
        Body(N=1)


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[body\nN = 3\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    bad.write_text("[body]\nN = 3\n[foo]\nx = 1\n")
    with pytest.raises(ConfigError, match=r"unknown table \[foo\]"):
        load_config(bad)
    bad.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="cannot be read"):
        load_config(bad)


CONFIG_CASES = {
    "defaults": [],
    "overrides": [
        "--set",
        "body.N=5",
        "--set",
        "body.m=[1.0, 2.5, 3.0, 2.5, 1.0]",
        "--set",
        "ground.friction=smooth",
        "--set",
        "drive.A=0.123456789012345",
        "--set",
        "solver.check=false",
        "--set",
        "run.output_dt=1e-7",
    ],
}


@pytest.mark.parametrize("case", list(CONFIG_CASES))
def test_wormsim_config_prints_what_reads_back_to_the_same_params(case, tmp_path, capsys):
    from wormsim.cli import main

    args = CONFIG_CASES[case]
    assert main(["config", *args]) == 0
    text = capsys.readouterr().out
    path = tmp_path / "printed.toml"
    path.write_text(text, encoding="utf-8")
    expected = load_config(None, args[1::2])
    assert load_config(path) == expected
    assert main(["config", "--config", str(path)]) == 0  # and prints the same again
    assert capsys.readouterr().out == text
    if case == "overrides":
        assert load_config(path).body.m == (1.0, 2.5, 3.0, 2.5, 1.0)


def test_wormsim_config_comments_every_key_with_unit_and_rule(capsys):
    import dataclasses

    from wormsim.cli import main
    from wormsim.params import SECTIONS

    assert main(["config"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "k = 500.0  # N m/rad; must be >= 0" in lines
    assert "b = 50.0  # N m s/rad; must be >= 0" in lines
    assert "soft_start = 1.0  # 1/s; must be >= 0 (0 switches the soft start off)" in lines
    assert "N = 20  # 1; must be an integer >= 2" in lines  # a pure number: "1", as in the JSON and the data
    assert 'friction = "stickslip"  # must be one of stickslip, smooth' in lines  # a name: no unit
    for table, cls in SECTIONS.items():
        at = lines.index(f"[{table}]")
        assert lines[at - 1].startswith("# ") and len(lines[at - 1]) > 5, table
        for f in dataclasses.fields(cls):
            unset = f.default is None  # a key that follows others when unset is shown commented out
            start = f"# {f.name} =  # " if unset else f"{f.name} = "
            line = next(x for x in lines[at:] if x.startswith(start))
            unit = f.metadata["unit"]
            assert (f"  # {unit}; " if unit else "  # ") in line, line  # a name or a switch: no unit
            assert f.metadata["rule"] in line and "  # -;" not in line, line
            if unset:
                assert f"unset: {f.metadata['follows']}" in line, line


def test_unset_keys_follow_their_keys_and_round_trip(tmp_path):
    from wormsim.config import commented_config_toml, load_config
    from wormsim.params import Params

    p = Params().updated({"joints.k": 800.0, "ground.mu": 0.2, "ground.mu0": 0.3, "ground.mu_lateral": 0.5})
    assert p.joints.stiffness_lateral == 800.0 and p.joints.damping_lateral == p.joints.b
    assert p.ground.kinetic == (0.2, 0.2, 0.5)
    assert p.ground.static == pytest.approx((0.3, 0.3, 0.75))  # the forward ratio mu0 / mu = 1.5
    assert not p.ground.isotropic and p.is_spatial and not Params().is_spatial
    path = tmp_path / "c.toml"
    path.write_text(commented_config_toml(p), encoding="utf-8")
    back = load_config(path)
    assert back == p and back.joints.k_lateral is None
    with pytest.raises(ConfigError, match=r"ground\.mu0_lateral = 0\.1: must be >= ground\.mu_lateral = 0\.5"):
        p.updated({"ground.mu0_lateral": 0.1})


def test_every_config_key_has_a_unit():
    import dataclasses

    from wormsim.params import SECTIONS

    for cls in SECTIONS.values():
        for f in dataclasses.fields(cls):
            unit = f.metadata.get("unit")
            quantity = f.metadata["kind"] in ("float", "int", "mass")
            assert isinstance(unit, str) and bool(unit) == quantity, f.name  # names, switches, tables: none
            assert "deg" not in unit and unit != "-", f.name  # a pure number is "1", as in the data


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "body.N=1"], "body.N = 1: must be an integer >= 2"),
        (["--set", "muscle.A=3"], "unknown table [muscle]"),
        (["--config", "/nonexistent/worm.toml"], "does not exist"),
    ],
)
def test_wormsim_config_bad_input_is_the_same_one_line_error_as_simulate(args, message, capsys):
    from wormsim.cli import main

    assert main(["config", *args]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("wormsim: error: ") and message in captured.err and captured.err.count("\n") == 1


@pytest.mark.parametrize(
    ("t_end", "settle"), [(30.0, 10.0), (120.0, 10.0), (29.0, 29.0 / 3), (5.0, 5.0 / 3), (0.3, 0.1)]
)
def test_an_unset_settling_time_adapts_to_the_run_s_length(t_end, settle):
    """Unset, run.t_settle is 10 s for runs of 30 s or more and a third of t_end below; set, it is itself."""
    p = Params().updated({"run.t_end": t_end})
    assert p.run.t_settle is None and p.run.settling_time == pytest.approx(settle, rel=1e-15)
    assert Params().updated({"run.t_end": t_end, "run.t_settle": 0.25}).run.settling_time == 0.25
    assert "t_settle" not in p.to_dict()["run"]  # a saved config keeps it unset: read back, it adapts again


def test_a_short_run_from_the_command_line_needs_no_settling_time(capsys):
    from wormsim.cli import main

    assert main(["simulate", "--t-end", "3", "--set", "body.N=4", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    # 2 pi / drive.omega = 3.14 s: no whole period fits, so the window starts at the settling time, t_end / 3
    assert (record["window_start"], record["window_end"]) == (1.0, 3.0)
    assert main(["simulate", "--t-end", "3", "--t-settle", "0.5", "--set", "body.N=4", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert (record["window_start"], record["window_end"]) == (0.5, 3.0)
