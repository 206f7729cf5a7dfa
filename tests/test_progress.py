"""Progress reports: plain lines with count, rate and ETA off a terminal; a tqdm bar on one."""

from __future__ import annotations

import io
import re

from wormsim.progress import Progress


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
