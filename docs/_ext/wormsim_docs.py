"""Sphinx extension of wormsim's documentation: references generated from the code's own metadata.

- ``.. wormsim-config::`` — every config table and key with its default, unit, rule and what it follows when
  unset, from :func:`wormsim.config.config_keys` (the rows ``wormsim config`` prints) and the keys' docstrings in
  :mod:`wormsim.params`;
- ``.. wormsim-metrics::`` — every metric with its unit (:data:`wormsim.units.METRIC_UNITS`) and definition (the
  field docstrings of :class:`wormsim.result.Metrics`);
- a sphinx-gallery scraper for the figures wormsim's plotting functions return (matplotlib ``Figure`` objects made
  without pyplot, which the matplotlib scraper does not see);
- a warning (an error under ``-W``) for every documented module, class, function or method without a docstring.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
import types
import weakref
from functools import cache

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

logger = logging.getLogger(__name__)

HARMONIC = re.compile(r"^(sin|cos)([1-4])$")


@cache
def field_docstrings(cls: type) -> dict[str, str]:
    """The attribute docstrings (a string literal right after a field) of ``cls`` and its bases."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object:
            continue
        try:
            tree = ast.parse(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, after in zip(body, body[1:], strict=False):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)
            ):
                docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _cell(text: str) -> str:
    """A list-table cell: one line of reST (escape the table's own ``|`` uses)."""
    return _one_line(text).replace("|", "\\|") or " "


def key_description(cls: type, name: str) -> str:
    """What a config key means: its docstring, or for a wave's Fourier coefficient the term it scales."""
    doc = field_docstrings(cls).get(name, "")
    match = HARMONIC.match(name)
    if not doc and match:
        kind, h = match.groups()
        doc = (
            f"Fourier coefficient of the wave's shape: the term ``{name} {kind}({h} phi)``, in the wave's unit "
            "(rad, or N m under the torque law); 0: the paper's sine."
        )
    return doc


class ConfigReference(SphinxDirective):
    """``.. wormsim-config::``: one table per config table, generated from the metadata ``wormsim config`` prints."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        from wormsim.config import config_keys, config_tables
        from wormsim.params import SECTIONS, Params

        tables = config_tables()
        keys = config_keys(Params())
        lines: list[str] = []
        for table, comment in tables.items():
            cls = SECTIONS[table]
            lines += [f".. rubric:: [{table}]", "", comment, ""]
            lines += [
                ".. list-table::",
                "   :header-rows: 1",
                "   :widths: 18 14 12 20 36",
                "   :class: wormsim-keys",
                "",
                "   * - key",
                "     - default",
                "     - unit",
                "     - rule",
                "     - meaning",
            ]
            for key in (k for k in keys if k.table == table):
                default = f"``{key.value}``" if key.value is not None else f"unset: {key.follows}"
                rule = key.rule if key.value is not None else f"{key.rule} when set"
                lines += [
                    f"   * - ``{table}.{key.name}``",
                    f"     - {_cell(default)}",
                    f"     - ``{key.unit}``" if key.unit else "     -",  # a name or a switch has no unit
                    f"     - {_cell(rule)}",
                    f"     - {_cell(key_description(cls, key.name))}",
                ]
            lines.append("")
        return self.parse(lines)

    def parse(self, lines: list[str]) -> list[nodes.Node]:
        container = nodes.container()
        self.state.nested_parse(StringList(lines, source="wormsim-config"), self.content_offset, container)
        return container.children


class MetricsReference(ConfigReference):
    """``.. wormsim-metrics::``: every field of :class:`wormsim.result.Metrics` with its unit and definition."""

    def run(self) -> list[nodes.Node]:
        from wormsim.result import Metrics
        from wormsim.units import METRIC_UNITS, NON_NUMERIC_METRICS

        docs = field_docstrings(Metrics)
        lines = [
            ".. list-table::",
            "   :header-rows: 1",
            "   :widths: 24 10 66",
            "   :class: wormsim-keys",
            "",
            "   * - metric",
            "     - unit",
            "     - definition",
        ]
        for f in dataclasses.fields(Metrics):
            if f.name not in docs:
                logger.warning(f"wormsim-metrics: Metrics.{f.name} has no docstring", location=self.get_location())
            unit = "(a name)" if f.name in NON_NUMERIC_METRICS else f"``{METRIC_UNITS.get(f.name, '?')}``"
            if f.name not in METRIC_UNITS and f.name not in NON_NUMERIC_METRICS:
                logger.warning(f"wormsim-metrics: {f.name} has no unit in METRIC_UNITS", location=self.get_location())
            lines += [f"   * - ``{f.name}``", f"     - {unit}", f"     - {_cell(docs.get(f.name, ''))}"]
        return self.parse(lines)


def check_docstring(app: Sphinx, what: str, name: str, obj: object, options: object, lines: list[str]) -> None:
    """Warn (an error under ``-W``) where a documented module, class, function or method has no docstring."""
    if what not in ("module", "class", "exception", "function", "method", "property"):
        return
    if not any(line.strip() for line in lines):
        logger.warning(f"missing docstring: {name}", type="wormsim", subtype="docstring")


def skip_type_aliases(app: Sphinx, what: str, name: str, obj: object, skip: bool, options: object) -> bool | None:
    """Leave type aliases (``Table = tuple[...]``) and imported names out of the members autodoc lists."""
    if isinstance(obj, types.GenericAlias):
        return True
    if what == "module" and not getattr(obj, "__module__", "wormsim").startswith("wormsim"):
        return True  # a name a module imported (Callable, ThreadPoolExecutor): documented where it is defined
    return None


_SCRAPED: weakref.WeakSet = weakref.WeakSet()
"""The figures already saved into the gallery."""


def figure_scraper(block: object, block_vars: dict, gallery_conf: dict) -> str:
    """Save each new matplotlib ``Figure`` that an example's code block left in its globals (not pyplot's own:
    the matplotlib scraper saves those)."""
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    paths = []
    for value in list(block_vars["example_globals"].values()):
        if isinstance(value, Figure) and value.canvas.manager is None and value not in _SCRAPED:
            path = next(block_vars["image_path_iterator"])
            value.savefig(path, dpi=100)
            _SCRAPED.add(value)
            paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])


def _get_sg_image_scraper() -> object:
    """sphinx-gallery's hook: ``image_scrapers = ("matplotlib", "wormsim_docs")`` names this module."""
    return figure_scraper


def setup(app: Sphinx) -> dict[str, object]:
    app.add_directive("wormsim-config", ConfigReference)
    app.add_directive("wormsim-metrics", MetricsReference)
    app.connect("autodoc-process-docstring", check_docstring, priority=100)  # before numpydoc rewrites it
    app.connect("autodoc-skip-member", skip_type_aliases)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
