"""The built documentation site in headless Chromium: it renders, its navigation and search work, images load.

The site is built by ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` (``.ci/run`` does it after
the test suite and then runs this file again with ``WORMSIM_DOCS_SITE_REQUIRED=1``, so that a missing site fails
there). Without the built site, or without Chromium, the tests skip and say why, as the animation test does.

Each check loads a copy of a page with a small script appended that reports what the browser sees into
attributes of ``<body>`` (the images' natural sizes, the search results), read back from ``--dump-dom``.
"""

from __future__ import annotations

import html
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SITE = Path(os.environ.get("WORMSIM_DOCS_SITE", ROOT / "docs" / "_build" / "html"))

PROBE = """
<script>
window.addEventListener("load", function () {
  setTimeout(function () {
    var images = Array.prototype.slice.call(document.images);
    var broken = images.filter(function (im) { return !(im.complete && im.naturalWidth > 0); });
    document.body.setAttribute("data-probe-images", String(images.length));
    var sources = broken.map(function (im) { return im.getAttribute("src"); });
    document.body.setAttribute("data-probe-broken", sources.join(" "));
    var results = document.querySelectorAll("#search-results ul.search li, ul.search li");
    document.body.setAttribute("data-probe-results", String(results.length));
    var links = Array.prototype.slice.call(results).map(function (li) {
      var a = li.querySelector("a"); return a ? a.getAttribute("href") : "";
    });
    document.body.setAttribute("data-probe-links", links.join(" "));
    document.body.setAttribute("data-probe-done", "1");
  }, 1500);
});
</script>
"""


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def built_site() -> Path:
    """The built site, or a skip (a failure under ``WORMSIM_DOCS_SITE_REQUIRED``) where it is not built."""
    if not (SITE / "index.html").is_file():
        if os.environ.get("WORMSIM_DOCS_SITE_REQUIRED"):
            pytest.fail(f"the documentation site is not built at {SITE}")
        pytest.skip(f"the documentation site is not built ({SITE}; `python -m sphinx -b html docs docs/_build/html`)")
    return SITE


@pytest.fixture(scope="module")
def site(built_site: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the built site (the probes are written into the copy, never into the build)."""
    if _chromium() is None:
        pytest.skip("Chromium is not installed (Debian package 'chromium'; .ci/run installs it where it can)")
    copy = tmp_path_factory.mktemp("site") / "html"
    shutil.copytree(built_site, copy)
    return copy


def _probe(page: Path, query: str = "", tmp: Path | None = None) -> tuple[dict[str, str], str]:
    """Load ``page`` (a copy with the probe appended, beside it) in headless Chromium; its body's attributes."""
    probe = page.with_name(f"_probe_{page.name}")
    text = page.read_text(encoding="utf-8")
    probe.write_text(text.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    profile = (tmp or page.parent) / "_chromium_profile"
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        "--virtual-time-budget=8000",
        "--allow-file-access-from-files",
    ]
    url = probe.resolve().as_uri() + query
    proc = subprocess.run([_chromium(), *flags, "--dump-dom", url], capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    body = re.search(r"<body[^>]*>", proc.stdout)
    assert body, proc.stdout[:500]
    attrs = {k: html.unescape(v) for k, v in re.findall(r'([\w-]+)="([^"]*)"', body.group(0))}
    assert attrs.get("data-probe-done") == "1", f"the page's load event did not fire: {page}"
    return attrs, proc.stdout


def test_index_renders_with_its_navigation_and_images(site, tmp_path):
    attrs, dom = _probe(site / "index.html", tmp=tmp_path)
    assert re.search(r"<title>[^<]*wormsim[^<]*</title>", dom)
    assert "<h1" in dom and "wormsim" in dom
    assert attrs["data-probe-broken"] == "", f"images that did not load: {attrs['data-probe-broken']}"
    assert int(attrs["data-probe-images"]) >= 1  # the animation
    # the navigation bar links every part of the documentation, and each link leads to a built page
    for part in (
        "getting-started.html",
        "tutorials/index.html",
        "howto/index.html",
        "reference/index.html",
        "background/index.html",
        "gallery/index.html",
        "changelog.html",
    ):
        assert f'href="{part}"' in dom, f"the index does not link {part}"
        assert (site / part).is_file(), part


def test_a_page_reached_by_the_navigation_renders_its_sidebar(site, tmp_path):
    attrs, dom = _probe(site / "tutorials" / "index.html", tmp=tmp_path)
    assert "bd-sidebar" in dom  # the theme's navigation column
    for page in ("paper-worm.html", "snake.html", "prototype.html"):
        assert f'href="{page}"' in dom, page
    assert attrs["data-probe-broken"] == ""


def test_search_finds_the_pages_of_a_word(site, tmp_path):
    attrs, _ = _probe(site / "search.html", "?q=sidewinder", tmp=tmp_path)
    assert int(attrs["data-probe-results"]) >= 1, attrs
    links = attrs["data-probe-links"].split()
    assert any("snake" in link for link in links), links  # the snake tutorial holds the sidewinder


def test_the_gallery_shows_its_thumbnails_and_each_example_its_figure(site, tmp_path):
    attrs, dom = _probe(site / "gallery" / "index.html", tmp=tmp_path)
    thumbs = re.findall(r'src="(\.\./_images/sphx_glr_\w+_thumb\.png)"', dom)
    assert len(thumbs) >= 4, thumbs
    assert attrs["data-probe-broken"] == "", f"images that did not load: {attrs['data-probe-broken']}"
    example = site / "gallery" / "plot_first_run.html"
    attrs, dom = _probe(example, tmp=tmp_path)
    assert re.search(r'src="\.\./_images/sphx_glr_plot_first_run_001\.png"', dom)
    assert attrs["data-probe-broken"] == ""
    assert 'href="../_downloads/' in dom and ".ipynb" in dom  # the script and its notebook to download


def test_the_configuration_page_lists_every_key_wormsim_config_prints_with_its_unit(built_site):
    from wormsim.config import commented_config_toml, config_keys
    from wormsim.params import Params

    page = html.unescape(re.sub(r"<[^>]+>", " ", (built_site / "reference" / "config.html").read_text("utf-8")))
    units = {(key.table, key.name): key.unit for key in config_keys(Params())}
    table = ""
    printed = 0
    for line in commented_config_toml(Params()).splitlines():
        if line.startswith("[") and line.endswith("]"):
            table = line[1:-1]
            continue
        key = re.match(r"^#?\s*(\w+) = [^#]*#\s*(.*)$", line)
        if not key:
            continue
        name, comment = key.groups()
        unit = units[table, name]
        printed += 1
        if not unit:  # a name or a switch: no unit printed, none on the page
            assert re.search(rf"{table}\.{name}\s", page), f"{table}.{name} is not on the configuration page"
            continue
        assert comment.startswith(f"{unit}; "), f"wormsim config prints {table}.{name} without its unit {unit}"
        unit_text = r"\s+".join(re.escape(part) for part in unit.split())
        row = re.search(rf"{table}\.{name}\s+(.*?)\s+{unit_text}\s", page)
        assert row, f"{table}.{name} ({unit}) is not on the configuration page"
    assert printed == len(units) > 70  # every key of every table was looked for
