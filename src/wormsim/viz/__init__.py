"""Pictures of wormsim runs, scans and optimisations (needs the ``plot`` extra).

The physics core never imports this package.  Its modules import matplotlib lazily (inside
functions), so :mod:`wormsim.viz.animation` can check a file name, and write an HTML animation,
without matplotlib installed.

Modules
-------

- :mod:`~wormsim.viz.animation`: ``wormsim animate``: GIF (Pillow), MP4 (imageio-ffmpeg), self-contained HTML, PNG
  still; spatial runs: a top view beside the side view, and a 3-D view on the HTML page.
- :mod:`~wormsim.viz.run_figures`: ``wormsim plot RUN_DIR``: snapshots (Fig. 4), centre of mass, angles, contacts,
  errors, energy; spatial runs: snapshots from above, ground tracks of head and centre of mass.
- :mod:`~wormsim.viz.baumgarte`: ``wormsim plot --baumgarte``: the two-mass rod of Fig. 6 with and without
  stabilisation.
- :mod:`~wormsim.viz.scan_figures`: ``wormsim plot SCAN.zarr`` and ``wormsim plot OPTDIR``: parameter maps,
  optimisation history.
- :mod:`~wormsim.viz.report`: ``wormsim report RUN_DIR``: the design report.
- ``data``: reading run directories, scan stores and optimisation logs, with one-line errors.
- :mod:`~wormsim.viz.spatial`: the spatial quantities of a run (y, lateral angles, ground speed): zeros for planar
  runs.
- ``style``: colours (Okabe-Ito, viridis), units of config keys, saving figures atomically.
"""

from __future__ import annotations

from wormsim.errors import ConfigError

__all__ = ["require"]

_EXTRA_HINT = "install wormsim[plot]"


def require(module: str, purpose: str, extra: str = "plot") -> None:
    """Import ``module`` or raise a one-line :class:`ConfigError` naming the extra that installs it (``plot``).

    Parameters
    ----------
    module : str
        Importable name, e.g. ``"matplotlib"``, ``"PIL"``, ``"imageio_ffmpeg"``.
    purpose : str
        What needs it, for the message, e.g. ``"plots"``.
    """
    import importlib

    try:
        importlib.import_module(module)
    except ImportError:
        hint = _EXTRA_HINT if extra == "plot" else f"install wormsim[{extra}]"
        raise ConfigError(f"{purpose} need the Python package {module!r}, not installed: {hint}") from None
