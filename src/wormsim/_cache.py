"""numba's on-disk cache kept in step with wormsim's sources.

numba keys a cached function on its own source file only: a kernel in one module that calls a law in another
(``solvers/fast.py`` calling ``forces.py``) keeps running the law it was compiled with after the law's file
changes.  An upgrade by pip rewrites every file, but an editable install or a working tree does not, and the
kernels would then run old physics without a word.  :func:`clear_stale_caches`, run when wormsim is imported,
compares a stamp of every source file (path, size, modification time) with the one it wrote beside the cache, and
when they differ deletes wormsim's cached functions (numba compiles them again, once) and writes the new stamp.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP_SUFFIX = "-sources.stamp"
"""The stamp's file is ``<package>-sources.stamp``, in the package's ``__pycache__`` (or in ``NUMBA_CACHE_DIR`` where
that is set)."""


def sources_stamp(package: Path) -> str:
    """A digest of every ``.py`` file below ``package``: relative path, size and modification time."""
    digest = hashlib.sha1()
    for path in sorted(package.rglob("*.py")):
        stat = path.stat()
        digest.update(f"{path.relative_to(package)}:{stat.st_size}:{stat.st_mtime_ns}\n".encode())
    return digest.hexdigest()


def _cache_files(root: Path, package: Path, in_package: bool) -> list[Path]:
    """wormsim's cached functions: in ``__pycache__`` beside the sources, or in ``NUMBA_CACHE_DIR``'s folders that
    numba names ``<folder>_<sha1 of the folder's path>`` for each source folder."""
    if in_package:
        return [p for pattern in ("*.nbi", "*.nbc") for p in package.rglob(pattern)]
    folders = {path.parent.resolve() for path in package.rglob("*.py")}
    names = [f"{d.name}_{hashlib.sha1(str(d).encode()).hexdigest()}" for d in folders]
    return [p for name in names for pattern in ("*.nbi", "*.nbc") for p in (root / name).glob(pattern)]


def clear_stale_caches(package: Path | None = None, depends_on: tuple[Path, ...] = ()) -> bool:
    """Delete the cached compiled functions of ``package`` (wormsim's by default) if any source file of it, or of
    the folders ``depends_on`` whose code it compiles in, changed since the cache's stamp; returns whether it did.
    Best effort: a cache it cannot read or write (a read-only install) is left as it is."""
    package = Path(__file__).resolve().parent if package is None else package
    override = os.environ.get("NUMBA_CACHE_DIR")
    root = Path(override) if override else package / "__pycache__"
    marker = root / f"{package.name}{STAMP_SUFFIX}"
    try:
        stamp = "".join(sources_stamp(folder) for folder in (package, *depends_on))
        if marker.is_file() and marker.read_text(encoding="ascii") == stamp:
            return False
        for path in _cache_files(root, package, not override):
            path.unlink(missing_ok=True)
        root.mkdir(parents=True, exist_ok=True)
        scratch = marker.with_name(f"{marker.name}.{os.getpid()}")
        scratch.write_text(stamp, encoding="ascii")
        os.replace(scratch, marker)
    except OSError:
        return False
    return True
