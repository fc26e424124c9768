"""The node's kernels compiled ahead of time into an extension module, so that its process never imports numba.

Importing numba and loading its cached machine code takes a second or more; the node starts often and computes one
state at a time. The install step (robot_dynamics.warm) compiles the entry points below with numba's `pycc` into
`_ahead.<python tag>.so` beside this file: the same functions as the JIT's, from the same sources, for the same
argument types and the same CPU: the same arithmetic in the same order (a test checks the outputs bit for bit).

The module is used only when a process asks for it (`choose`, which the node's executable calls before it builds a
model) and its stamp matches: the kernels' sources (rowwise.py's too), numba's version and this machine's CPU, since
it is compiled for the host CPU as the JIT is. Anything else — no module, a stale one, a kernel it does not hold
(the thread pool, the Jacobian, mimic joints) — takes the JIT, which imports numba at that first use. The compiled
functions do not check their argument types as the JIT's dispatcher does: their callers pass only arrays they made
or checked.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import platform
import sys
import sysconfig
from pathlib import Path
from types import ModuleType

from robot_dynamics.dynamics.kernels.cache import FROZEN_FROM, PACKAGE, kernel_sources, sources_digest

NAME = "_ahead"
STAMP = f"{NAME}.sha256"

_F2 = "f8[:, ::1]"
_TERMS = "void(f8[::1], f8[::1], f8[::1], f8[::1], f8[:, ::1], b1)"
_TERMS_BATCH = "void(f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], b1)"
_MESSAGE = (
    "i8(u1[::1], i8[:, ::1], u1[::1], i8[::1], i8[::1], i8[::1], f8[:, ::1], f8[::1], f8[:, ::1], f8[:, ::1], u1[::1],"
    " u1[::1])"
)
_DIFFERENTIATE = f"Tuple(({_F2}, b1[::1]))(i8[::1], {_F2}, f8, i8[::1], f8[::1], f8[::1], b1[::1])"
_KERNELS = __package__
# (exported name, module, function, signature): each signature is one its callers use with the JIT.
EXPORTS = (
    ("unpack", f"{_KERNELS}.algebra", "unpack", f"Tuple(({_F2}, f8[::1], {_F2}))(f8[::1])"),
    ("block_rows", f"{_KERNELS}.terms", "block_rows", "i8(f8[::1], i8)"),
    ("inverse_dynamics", f"{_KERNELS}.terms", "inverse_dynamics", _TERMS),
    ("inverse_dynamics_batch", f"{_KERNELS}.terms", "inverse_dynamics", _TERMS_BATCH),
    ("command_from_message", f"{_KERNELS}.message", "command_from_message", _MESSAGE),
    ("mass_matrix", f"{_KERNELS}.configuration", "mass_matrix", f"void(f8[::1], f8[::1], {_F2})"),
    ("differentiate", "robot_dynamics.rowwise", "differentiate", _DIFFERENTIATE),  # acceleration_source differentiate
)
ROWWISE = PACKAGE.parent.parent / "rowwise.py"  # the one exported module outside the kernels' package

_chosen: list[ModuleType] = []  # the process's choice (`choose`): the module, or nothing for the JIT


def stamp() -> str:
    """What the module must have been compiled from and for: the kernels' sources (and rowwise.py's), numba's
    version, the CPU."""
    digest = hashlib.sha256(sources_digest([*kernel_sources(), *FROZEN_FROM, ROWWISE]).encode())
    digest.update(f"{sys.version}\0{_cpu()}\0".encode() + _numba_version())
    return digest.hexdigest()


def _numba_version() -> bytes:
    """numba's _version.py as installed, found without importing numba (or importlib.metadata, slower still)."""
    spec = importlib.util.find_spec("numba")
    if spec is None or spec.origin is None:
        return b"no numba"
    try:
        return Path(spec.origin).with_name("_version.py").read_bytes()
    except OSError:
        return b"numba without _version.py"


def _cpu() -> str:
    """The host CPU as the compiler sees it: its model and instruction-set flags (Linux), else what Python knows."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    wanted = ("model name", "flags", "Features", "CPU part")
    return "\n".join(sorted({line for line in lines if line.split(":")[0].strip() in wanted}))


def module_path(directory: Path = PACKAGE) -> Path:
    return directory / f"{NAME}{sysconfig.get_config_var('EXT_SUFFIX')}"


def build(directory: Path = PACKAGE) -> Path:
    """Compile EXPORTS into the extension module in `directory` (about 15 s), its stamp beside it; its path."""
    import warnings

    from numba.core.errors import NumbaPendingDeprecationWarning

    with warnings.catch_warnings():  # pycc is pending deprecation in numba 0.68; it is what compiles ahead here
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC

    cc = CC(NAME)
    cc.output_dir = str(directory)
    cc.target_cpu = "host"  # what the JIT compiles for: the same instructions, and its speed
    cc.verbose = False
    for exported, module, function, signature in EXPORTS:
        kernel = getattr(importlib.import_module(module), function)
        cc.export(exported, signature)(kernel.py_func)
    (directory / STAMP).unlink(missing_ok=True)
    cc.compile()
    (directory / STAMP).write_text(stamp())
    return module_path(directory)


def load(directory: Path = PACKAGE) -> ModuleType | None:
    """The compiled module in `directory` if its stamp is this machine's and these sources'; None otherwise."""
    try:
        if (directory / STAMP).read_text() != stamp() or not module_path(directory).is_file():
            return None
    except OSError:
        return None
    spec = importlib.util.spec_from_file_location(f"{__package__}.{NAME}", module_path(directory))
    if spec is None or spec.loader is None:
        return None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def choose(directory: Path = PACKAGE) -> bool:
    """Use the compiled module from now on in this process, if it is there and up to date; whether it is."""
    if not _chosen:
        module = load(directory)
        if module is not None:
            _chosen.append(module)
    return bool(_chosen)


def chosen() -> ModuleType | None:
    """The module this process chose (`choose`), or None: the JIT."""
    return _chosen[0] if _chosen else None
