"""The README's and the documentation pages' code blocks run as written.

Every fenced ```python and ```console block of ``README.md`` and ``docs/**/*.md`` is executed, in the order of its
page, in a fresh working directory that holds the repository's ``examples/`` (the pages' commands are those of a
clone): a page's Python blocks share one namespace, as a reader running them in turn would, and each ``$ `` line
of a console block must exit with status 0. A block preceded by ``<!-- skip: REASON -->`` is not run (it installs
packages, or takes minutes); the reason is shown in the test report. Other fences (``text``, ``toml``) are not code.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
PAGES = [p for p in PAGES if "_build" not in p.parts and "gallery" not in p.parts]

FENCE = re.compile(r"^```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^```\s*$", re.M | re.S)
SKIP = re.compile(r"<!--\s*skip:\s*(?P<reason>.*?)\s*-->\s*$")
RUN_LANGS = ("python", "console")


@dataclass(frozen=True)
class Block:
    """One fenced code block of a page."""

    page: Path
    line: int
    lang: str
    code: str
    skip: str | None

    @property
    def name(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def page_blocks(page: Path) -> list[Block]:
    """The ```python and ```console blocks of ``page``, with the skip reason written above each, if any."""
    text = page.read_text(encoding="utf-8")
    blocks = []
    for match in FENCE.finditer(text):
        lang = match.group("lang")
        if lang not in RUN_LANGS:
            continue
        before = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1]
        skip = SKIP.search(before)
        line = text.count("\n", 0, match.start()) + 1
        blocks.append(Block(page, line, lang, match.group("body"), skip.group("reason") if skip else None))
    return blocks


def console_commands(code: str) -> list[str]:
    """The commands of a console block: each ``$ `` line with its continuation lines (a trailing backslash)."""
    commands: list[str] = []
    current: list[str] | None = None
    for raw in code.splitlines():
        if current is not None:
            current.append(raw)
        elif raw.startswith("$ "):
            current = [raw[2:]]
        else:
            continue  # output shown after a command
        if not raw.rstrip().endswith("\\"):
            commands.append("\n".join(current))
            current = None
    if current is not None:
        commands.append("\n".join(current))
    return commands


def test_the_extractor_reads_fences_skips_and_continuations(tmp_path):
    page = tmp_path / "p.md"
    page.write_text(
        "text\n\n```python\nx = 1\n```\n\n<!-- skip: too slow -->\n```console\n$ a \\\n    b\nout\n$ c\n```\n"
        "\n```text\n$ not run\n```\n",
        encoding="utf-8",
    )
    blocks = page_blocks(page)
    assert [(b.lang, b.line, b.skip) for b in blocks] == [("python", 3, None), ("console", 8, "too slow")]
    assert console_commands(blocks[1].code) == ["a \\\n    b", "c"]


def test_every_page_has_code_and_the_readme_shows_both_kinds():
    langs = {b.lang for b in page_blocks(ROOT / "README.md") if b.skip is None}
    assert langs == {"python", "console"}
    assert len(PAGES) > 20


@pytest.fixture(scope="module")
def workdirs(tmp_path_factory: pytest.TempPathFactory) -> dict[Path, Path]:
    """One working directory per page, holding a link to the repository's examples."""
    dirs: dict[Path, Path] = {}
    for page in PAGES:
        d = tmp_path_factory.mktemp(page.stem)
        (d / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
        dirs[page] = d
    return dirs


@pytest.fixture(scope="module")
def namespaces() -> dict[Path, dict]:
    """One Python namespace per page, shared by its blocks in order."""
    return {}


def _environment() -> dict[str, str]:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONHASHSEED="0")
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return env


SHELL = {"|", "||", "&&", ";", ">", ">>", "<", "2>", "&"}
"""Words that make a console command the shell's (run as a subprocess of bash)."""


def _cli(argv: list[str]) -> int:
    """``wormsim ARGV`` through :func:`wormsim.cli.main`, as the console script calls it; its exit status."""
    from wormsim.cli import main

    try:
        return main(argv)
    except SystemExit as stop:  # argparse's --help and usage errors
        return int(stop.code or 0)


ALL_BLOCKS = [b for page in PAGES for b in page_blocks(page)]


@pytest.mark.parametrize("block", ALL_BLOCKS, ids=[b.name for b in ALL_BLOCKS])
def test_code_block_runs(block: Block, workdirs, namespaces, monkeypatch):
    if block.skip is not None:
        pytest.skip(f"not run: {block.skip}")
    cwd = workdirs[block.page]
    if block.lang == "console":
        for command in console_commands(block.code):
            words = shlex.split(command.replace("\\\n", " "))
            assert words[0] in {"wormsim", "python"}, f"{block.name}: an unexpected command {words[0]!r}"
            if words[0] == "wormsim" and not SHELL.intersection(words):
                # the console script's own entry point, in this process: what `wormsim ...` runs, without paying a
                # new interpreter and the loading of the compiled code for every command
                monkeypatch.chdir(cwd)
                monkeypatch.setenv("MPLBACKEND", "Agg")
                code = _cli(words[1:])
                assert code == 0, f"{block.name}: `{command}` exited {code}"
                continue
            proc = subprocess.run(
                ["bash", "-c", command], cwd=cwd, env=_environment(), capture_output=True, text=True, timeout=600
            )
            assert proc.returncode == 0, f"{block.name}: `{command}` exited {proc.returncode}:\n{proc.stderr[-2000:]}"
        return
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.chdir(cwd)
    namespace = namespaces.setdefault(block.page, {"__name__": f"docs_{block.page.stem}"})
    exec(compile(block.code, block.name, "exec"), namespace)  # noqa: S102  (the page's own code, as a reader runs it)
