"""The guard of numba's on-disk cache of the kernels: cleared whenever any source they are compiled from changed.

numba checks a cached function against its own file only, so a kernel inlining a helper from another module would
load stale machine code after an edit of that helper alone: the package stamps the digest of all its sources instead.

`clear_if_stale` runs from jit.py, which every module with compiled code imports its decorators from, so it runs
before the first of them is imported, whichever that is (this module itself imports numba only then). It finds the
directory numba caches these modules in the way numba does (NUMBA_CACHE_DIR, else the `__pycache__` next to them
when writable, else the user-wide cache), compares the sha256 of the sources with the stamp kept there, and on a
difference (or without a stamp) deletes those modules' cache files (`<module>.<function>-<line>.py<ver>.nbi`, and
the `.nbc` data files they index) and writes the new stamp. Where numba has no writable directory it does nothing.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

from robot_dynamics import errors, spatial

PACKAGE = Path(__file__).parent
# Besides the package's own modules, the kernels freeze StateError and REVOLUTE into their machine code.
FROZEN_FROM = (Path(errors.__file__), Path(spatial.__file__))
STAMP = "sources.sha256"


def sources_digest(paths: Iterable[Path]) -> str:
    """sha256 over the names and contents of the files, in the order of their names."""
    digest = hashlib.sha256()
    for path in sorted(paths, key=lambda p: (p.name, str(p))):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def kernel_sources(package: Path = PACKAGE) -> list[Path]:
    """The package's modules, in the order of their names."""
    return sorted(package.glob("*.py"))


def cache_directory(source: Path) -> Path | None:
    """Where numba caches the functions of `source`: its own locators, tried in its own order; None if none fits."""
    from numba.core import caching

    # numba's locators in the order it tries them (its class is CacheImpl in numba 0.68, _CacheImpl before).
    for locator in (caching.CacheImpl if hasattr(caching, "CacheImpl") else caching._CacheImpl)._locator_classes:
        found = locator.from_function(cache_directory, str(source))  # the function only names a first line
        if found is not None:
            return Path(found.get_cache_path())
    return None


def clear_if_stale(package: Path = PACKAGE, frozen_from: Iterable[Path] = FROZEN_FROM) -> bool:
    """Delete the cached machine code of the package's modules if their sources changed; whether it did."""
    modules = kernel_sources(package)
    directory = cache_directory(modules[0])
    if directory is None:
        return False
    stamp = directory / STAMP
    digest = sources_digest([*modules, *frozen_from])
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:  # no stamp yet
        pass
    try:
        for module in modules:
            for cached in [*directory.glob(f"{module.stem}.*.nbi"), *directory.glob(f"{module.stem}.*.nbc")]:
                cached.unlink(missing_ok=True)
        written = directory / f"{STAMP}.{os.getpid()}"
        written.write_text(digest)
        os.replace(written, stamp)  # whole or not at all, for a process starting at the same time
    except OSError:  # the directory turned read-only: numba cannot write there either
        return False
    return True
