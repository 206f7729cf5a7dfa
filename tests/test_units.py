"""Units: one table (wormsim.units.METRIC_UNITS) behind the JSON, the NetCDF attributes and the scan store."""

from __future__ import annotations

import dataclasses
import json

import xarray as xr

from wormsim.cli import main
from wormsim.result import Metrics
from wormsim.search._store import VARIABLES
from wormsim.units import METRIC_UNITS, NON_NUMERIC_METRICS

SHORT = ["--t-end", "0.5", "--set", "run.t_settle=0"]


def test_every_numeric_metric_has_a_unit():
    fields = {f.name for f in dataclasses.fields(Metrics)}
    assert NON_NUMERIC_METRICS <= fields
    missing = fields - NON_NUMERIC_METRICS - set(METRIC_UNITS)
    assert not missing, f"metrics without a unit in wormsim.units.METRIC_UNITS: {sorted(missing)}"


def test_angles_are_radians_and_counts_are_pure_numbers():
    assert METRIC_UNITS["max_rod_angle"] == "rad"
    assert METRIC_UNITS["mean_speed"] == "m/s"
    for name in ("stick_events", "slip_events", "contact_switches", "n_steps", "cost_of_transport"):
        assert METRIC_UNITS[name] == "1"
    assert not any("deg" in unit for unit in METRIC_UNITS.values())


def test_scan_store_variables_carry_the_same_units():
    for name, (_, attrs) in VARIABLES.items():
        if name in METRIC_UNITS:
            assert attrs["units"] == METRIC_UNITS[name], name
        else:
            assert name in ("status", "message") and "units" not in attrs


def test_json_and_netcdf_carry_the_units(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", *SHORT, "--json", "--out", str(out)]) == 0
    record = json.loads(capsys.readouterr().out)
    units = record["units"]
    numeric = {k for k, v in record.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    assert numeric <= set(units)
    assert units == {k: METRIC_UNITS[k] for k in units}
    assert units["max_rod_angle"] == "rad" and record["max_rod_angle"] < 3.2  # radians in data
    with xr.open_dataset(out / "result.nc") as ds:
        assert json.loads(ds.attrs["metric_units_json"]) == units
        assert ds["vx"].attrs["units"] == "m/s" and ds["psi"].attrs["units"] == "rad"


def test_human_text_shows_degrees_marked_deg(capsys):
    assert main(["simulate", *SHORT]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("max rod angle"))
    assert line.rstrip().endswith("deg from +x")
    assert 1.0 < float(line.split()[3]) < 180.0  # degrees, not radians (0.41 rad here)


def test_contact_state_in_a_saved_run_is_a_pure_number(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", *SHORT, "--out", str(out)]) == 0
    with xr.open_dataset(out / "result.nc") as ds:
        assert ds["contact_state"].attrs["units"] == "1"  # a flag (0, 1, 2): a pure number
        assert ds["contact_state"].attrs["flag_values"].tolist() == [0, 1, 2]


def test_scan_store_coordinates_carry_the_config_units(tmp_path, capsys):
    out = tmp_path / "scan"
    argv = ["scan", "--grid", "joints.k=400,500", "--grid", "body.N=6,7", "--set", "run.t_end=0.5"]
    assert main([*argv, "--set", "run.t_settle=0", "--out", str(out), "--quiet"]) == 0
    from wormsim.search import open_scan

    ds = open_scan(out)
    assert ds["joints.k"].attrs["units"] == "N m/rad"  # the config's unit of joints.k
    assert ds["body.N"].attrs["units"] == "1"  # a pure number, as the config spells it too
    assert ds["joints.k"].attrs["long_name"] == "config key joints.k"


def test_the_units_docstring_tells_data_from_config_spelling():
    import wormsim.units

    doc = wormsim.units.__doc__ or ""
    assert "same spelling" not in doc and "spelling is that of the config" not in doc
    assert '"1"' in doc and "``-``" not in doc
