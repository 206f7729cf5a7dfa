"""Progress reports: plain lines with count, rate and ETA off a terminal; a tqdm bar on one."""

from __future__ import annotations

import importlib
import io
import re
import sys
from typing import TextIO

import pytest

from wormsim.progress import FALLBACK_COLUMNS, Progress, bar_columns


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_count_rate_and_eta_when_not_a_terminal():
    stream = io.StringIO()
    with Progress(10, "scan", "point", initial=4, stream=stream, interval=0.0) as bar:
        bar.update(2)
        bar.update(4)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("scan: 6/10 points (60 %), ")
    assert lines[-1].startswith("scan: 10/10 points (100 %), ")
    assert re.search(r"[\d.e+]+ points/s, elapsed \d+:\d\d, ETA (\d+:\d\d|\?)$", lines[0])
    assert "\r" not in stream.getvalue()


def test_a_quiet_interval_prints_only_the_final_line():
    stream = io.StringIO()
    with Progress(3, "optimize", "evaluation", stream=stream, interval=3600.0) as bar:
        for _ in range(3):
            bar.update()
    assert stream.getvalue().splitlines() == [stream.getvalue().splitlines()[-1]]
    assert stream.getvalue().startswith("optimize: 3/3 evaluations (100 %)")


def test_a_terminal_gets_a_tqdm_bar_and_disabled_reports_nothing():
    stream = _Terminal()
    with Progress(5, "scan", "point", stream=stream) as bar:
        bar.update(5)
    assert "5/5" in stream.getvalue() and "\r" in stream.getvalue()
    silent = io.StringIO()
    with Progress(5, "scan", stream=silent, enabled=False) as bar:
        bar.update(5)
    assert silent.getvalue() == ""


def _zero_column_terminal(columns: int = 0, rows: int = 0) -> tuple[int, TextIO]:
    """A pseudo-terminal of ``columns`` x ``rows`` (0 x 0 as some containers report); (master fd, writable stream)."""
    pty = pytest.importorskip("pty")
    fcntl = pytest.importorskip("fcntl")
    termios = pytest.importorskip("termios")
    import os
    import struct

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, columns, 0, 0))
    assert tuple(os.get_terminal_size(slave)) == (columns, rows)
    return master, os.fdopen(slave, "w", encoding="utf-8")


def _read_all(master: int) -> str:
    import os
    import select

    chunks = []
    while select.select([master], [], [], 0.2)[0]:
        chunk = os.read(master, 65536)
        if not chunk:
            break
        chunks.append(chunk)
    return b"".join(chunks).decode("utf-8", "replace")


@pytest.mark.parametrize("columns", [None, "0", "60"])
def test_a_terminal_of_zero_columns_gets_a_drawn_bar(columns, monkeypatch):
    import os

    if columns is None:
        monkeypatch.delenv("COLUMNS", raising=False)
    else:
        monkeypatch.setenv("COLUMNS", columns)
    master, stream = _zero_column_terminal()
    try:
        with Progress(10, "scan", "point", stream=stream) as bar:
            bar.update(3)
            bar.update(7)
        stream.flush()
        text = _read_all(master)
    finally:
        stream.close()
        os.close(master)
    last = [part for part in text.replace("\n", "\r").split("\r") if part.strip()][-1]
    assert "10/10" in last and "scan" in last and "|" in last
    assert len(last) == (int(columns) if columns == "60" else FALLBACK_COLUMNS)


def test_bar_columns_follow_the_terminal_or_fall_back(monkeypatch):
    monkeypatch.setenv("COLUMNS", "0")
    assert bar_columns(_Terminal()) == FALLBACK_COLUMNS  # no file descriptor, no usable $COLUMNS
    monkeypatch.setenv("COLUMNS", "100")
    assert bar_columns(_Terminal()) == 100


@pytest.mark.parametrize(("columns", "rows"), [(0, 0), (100, 0)])
def test_a_bar_on_stderr_of_a_terminal_of_zero_rows_is_drawn(columns, rows, monkeypatch):
    """The real case: the bar goes to ``sys.stderr``, so tqdm reads the terminal's size (0 rows: it drew nothing)."""
    import os

    monkeypatch.delenv("COLUMNS", raising=False)
    monkeypatch.delenv("LINES", raising=False)
    master, stream = _zero_column_terminal(columns, rows)
    monkeypatch.setattr(sys, "stderr", stream)
    try:
        with Progress(10, "scan", "point") as bar:  # the default stream: sys.stderr
            bar.update(3)
            bar.update(7)
        stream.flush()
        text = _read_all(master)
    finally:
        stream.close()
        os.close(master)
    parts = [part for part in text.replace("\n", "\r").split("\r") if part.strip()]
    assert parts, f"no bar drawn: {text!r}"
    assert "10/10" in parts[-1] and "scan" in parts[-1] and "|" in parts[-1]
    assert len(parts[-1]) == (columns or FALLBACK_COLUMNS)


@pytest.mark.parametrize("spatial", [False, True], ids=["planar", "spatial"])
@pytest.mark.parametrize("check", [True, False])
def test_a_long_metrics_only_fast_run_reports_its_progress_and_keeps_its_result(check, spatial, monkeypatch, capsys):
    """A metrics-only fast run of at least PROGRESS_MIN_STEPS steps, planar or spatial, reports its checkpoints (the
    coarser run of the step-doubling check counts half as many more); its metrics are those of the run that reports
    nothing."""
    import dataclasses

    from wormsim import Params, simulate_metrics

    simulate_module = importlib.import_module("wormsim.simulate")

    monkeypatch.setattr(simulate_module, "PROGRESS_MIN_STEPS", 1000)  # a short run stands for a long one
    snake = {"drive_lateral.A": 0.4, "drive_lateral.theta": 0.8, "joints.k_lateral": 800.0} if spatial else {}
    params = Params().updated({"body.N": 6, "run.t_end": 8.0, "solver.check": check, **snake})
    assert params.is_spatial == spatial
    quiet = simulate_metrics(params)
    assert capsys.readouterr().err == ""
    loud = simulate_metrics(params, progress=True)
    total = 150 if check else 100
    assert f"simulate: {total}/{total} checkpoints (100 %)" in capsys.readouterr().err
    untimed = {"wall_time_s": 0.0, "load_time_s": 0.0}
    assert dataclasses.replace(loud, **untimed) == dataclasses.replace(quiet, **untimed)


def test_the_cli_shows_a_fast_run_s_progress_on_a_terminal_only_and_never_with_quiet(monkeypatch, capsys):
    simulate_module = importlib.import_module("wormsim.simulate")
    from wormsim.cli import main

    monkeypatch.setattr(simulate_module, "PROGRESS_MIN_STEPS", 1000)
    argv = ["simulate", "--t-end", "8", "--set", "body.N=6", "--set", "solver.check=false"]
    assert main(argv) == 0
    assert "checkpoint" not in capsys.readouterr().err  # stderr is not a terminal here
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert main(argv) == 0
    assert "checkpoint" in capsys.readouterr().err
    assert main([*argv, "--quiet"]) == 0
    assert "checkpoint" not in capsys.readouterr().err
    assert main(["simulate", "--integrator", "reference", "--t-end", "0.5", "--set", "body.N=4", "--quiet"]) == 0
    assert "checkpoint" not in capsys.readouterr().err
