"""The one decorator for compiled kernels: ``kernel``, numba's ``njit`` with the project's settings.

Why compiled kernels (and numba): a law must be written once and give the same bits for one robot
and for N robots in a batch. Written over an array namespace, the N = 1 path would run on Python
floats (``math``) and the N > 1 path on numpy arrays; but numpy's SIMD ``tanh`` and ``exp`` differ
from libm's in the last bit for a fifth and a twentieth of their inputs on AVX-512 machines
(measured on numpy 2.4), and a closed loop on contact physics amplifies one ulp into a different
trajectory. A numba kernel is one compiled formulation: a robot's result is the same whether it
runs alone or in any lane of a batch, and its per-call overhead on one robot is below numpy's
(``benchmarks/bench_law.py`` measures it).

Settings, and why:

- ``error_model="numpy"``: a division by zero gives inf/NaN instead of raising, so one robot's
  failure is a status code, not an exception that stops the batch;
- ``fastmath=False``: IEEE semantics, no reassociation or FMA contraction;
- ``cache=True``: compiled code is cached beside the module (or in numba's user cache), so only
  the first import after an install pays the compile;
- no Intel SVML: vectorised math over a loop would make a robot's result depend on its position
  in the batch (lane vs. remainder). numba uses SVML only where Intel's ``icc_rt`` is installed
  and ``NUMBA_DISABLE_INTEL_SVML`` is not set before numba is imported; this module changes
  nothing in numba's configuration, it checks: a kernel made while numba uses SVML raises
  :class:`KernelSettingsError`, and so does a kernel asked for ``fastmath`` or without IEEE
  semantics.

``NUMBA_DISABLE_JIT=1`` runs every kernel as plain Python, for debugging.

The cache: numba keys a cached kernel on its own source file only, so a kernel that calls a
kernel of another file (``controllers._pymath``, say), or reads a constant of another module
(numba freezes globals into the machine code), would keep stale code after that other file
changed. The cache therefore lives in a folder named by a fingerprint of the sources the kernels
are compiled from (:func:`kernel_sources`): every file that defines a kernel, and every module of
the package those import, directly or not. An edit of any of them compiles everything afresh
(once); an edit elsewhere (the command line, the figures, the recording) recompiles nothing.

The folder is ``$XDG_CACHE_HOME/ssmr-mj/numba-<numba>-<fingerprint>`` (else ``~/.cache/...``,
else the temporary folder), or ``NUMBA_CACHE_DIR`` where that is set. It is given to each kernel
as it is made (numba reads ``numba.config.CACHE_DIR`` only then): numba's configuration is the
same before and after, for every other numba user of the process. Folders of other fingerprints
that were not used for :data:`PRUNE_AFTER_DAYS` days are removed (a folder is marked used when a
process picks it); so are all but the :data:`KEEP_CACHES` most recently used.

The first run: ``cache_is_cold()`` says, before anything is called, whether the cache holds fewer
than half of the kernels defined so far (numba's ``*.nbi`` index files, one per cached kernel), so
the command line can say that a compile is coming; ``compile_timer()`` measures the time numba
spends compiling or loading kernels from the cache (its compiler lock held), so a run can keep it
out of its wall time.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numba
from numba.core import event as _event

__all__ = [
    "COMPILE_ESTIMATE",
    "KEEP_CACHES",
    "PRUNE_AFTER_DAYS",
    "CompileTime",
    "KernelSettingsError",
    "cache_dir",
    "cache_is_cold",
    "cold_cache_notice",
    "compile_timer",
    "fingerprint",
    "kernel",
    "kernel_sources",
    "native_callback",
]

#: How long compiling a MuJoCo run's kernels takes on 2 free cores (``compile_s`` 40 s for the
#: first `ssmr-mj run figure-eight` after a fresh install on the development machine, 2026-12-20;
#: longer on a loaded one).
COMPILE_ESTIMATE = "40-60 s"

#: Every kernel made by ``kernel`` in this process (the dispatchers), in definition order.
KERNELS: list = []


#: Cache folders of other fingerprints unused for this many days are removed [d].
PRUNE_AFTER_DAYS = 14
#: At most this many cache folders are kept (the most recently used).
KEEP_CACHES = 6


class KernelSettingsError(RuntimeError):
    """A kernel would be compiled with settings that break "a robot gives the same bits alone
    and in any lane of a batch": Intel SVML in use, ``fastmath``, or no IEEE error model."""


def _module_name(f: Path, top: Path) -> str:
    """The import name of the source ``f`` under ``top`` (``controllers/`` is
    ``ssmr_mj.controllers``, as installed)."""
    parts = list(f.relative_to(top).with_suffix("").parts)
    if parts[0] == "controllers":
        parts.insert(0, "ssmr_mj")
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


_FROM = re.compile(r"^[ \t]*from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)", re.M)
_IMPORT = re.compile(r"^[ \t]*import[ \t]+([^\n]*)", re.M)
_KERNEL = re.compile(r"^[ \t]*@(?:\w+\.)*kernel\b", re.M)


def _imports(text: str, name: str, is_package: bool, modules: set[str] | dict) -> set[str]:
    """The absolute names of the ``modules`` a module's text imports: ``from a import b`` gives
    ``a.b`` where that is a module, else ``a`` (whose namespace holds ``b``). A plain scan of the
    lines, not a parse: an import written in a docstring counts too, which can only add a file to
    the fingerprint, never leave one out."""
    pkg = name if is_package else name.rpartition(".")[0]
    out: set[str] = set()
    for m in _IMPORT.finditer(text):
        out.update(a.split()[0] for a in m.group(1).split("#")[0].split(",") if a.strip())
    for m in _FROM.finditer(text):
        base, names = m.group(1), m.group(2)
        level = len(base) - len(base.lstrip("."))
        base = base[level:]
        if level:
            up = pkg.split(".")[: len(pkg.split(".")) - (level - 1)]
            base = ".".join([*up, base] if base else up)
        for a in re.sub(r"#[^\n]*", "", names).strip("()").split(","):
            if a.split():
                sub = f"{base}.{a.split()[0]}"
                out.add(sub if sub in modules else base)
    return {m for m in out if m in modules}


def kernel_sources(top: Path | None = None) -> list[Path]:
    """The sources the kernels are compiled from, sorted: every file of ``controllers/`` and
    ``ssmr_mj/`` under ``top`` (default: the folder that holds this package) with a function
    decorated ``@kernel``, and every module of the package those import, directly or not. (A
    package's ``__init__`` counts where names are imported from it, not for being a parent: a
    kernel's machine code holds the globals its own file imports, nothing else.)"""
    top = Path(__file__).resolve().parent.parent if top is None else Path(top)
    files: dict[str, Path] = {}
    for root in (top / "controllers", top / "ssmr_mj"):
        for f in sorted(root.rglob("*.py")) if root.is_dir() else ():
            files.setdefault(_module_name(f, top), f)
    texts = {m: f.read_text(encoding="utf-8") for m, f in files.items()}
    todo = [m for m, t in texts.items() if _KERNEL.search(t)]
    seen: set[str] = set()
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        is_pkg = files[m].name == "__init__.py"
        todo += [i for i in _imports(texts[m], m, is_pkg, files) if i not in seen]
    return sorted(files[m] for m in seen)


def fingerprint(top: Path | None = None) -> str:
    """A hash of the sources the kernels are compiled from (:func:`kernel_sources`), their paths
    and their bytes."""
    top = Path(__file__).resolve().parent.parent if top is None else Path(top)
    h = hashlib.sha256()
    for f in kernel_sources(top):
        h.update(str(f.relative_to(top).as_posix()).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _writable(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=d, prefix=".probe-")
        probe.close()
        return True
    except OSError:
        return False


def _prune(base: Path, current: Path) -> None:
    """Remove the cache folders under ``base`` (``numba-*``) other than ``current`` that were not
    used for ``PRUNE_AFTER_DAYS`` days, and all but the ``KEEP_CACHES`` most recently used. A
    folder another process is using now was marked used when it was picked: it is kept."""
    try:
        os.utime(current)  # marked used
        others = [d for d in base.glob("numba-*") if d.is_dir() and d != current]
        others.sort(key=lambda d: d.stat().st_mtime, reverse=True)
        old = time.time() - PRUNE_AFTER_DAYS * 86400.0
        for k, d in enumerate(others):
            if k >= KEEP_CACHES - 1 or d.stat().st_mtime < old:
                shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass  # a cache that cannot be tidied is still a cache


def cache_dir() -> Path | None:
    """The folder of the compiled kernels' cache: ``NUMBA_CACHE_DIR`` if set, else the project's
    own folder for this numba and this fingerprint (created; old ones pruned); None if no folder
    is writable (numba's own default then, beside each source file)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    name = f"numba-{numba.__version__}-{fingerprint()}"
    xdg = os.environ.get("XDG_CACHE_HOME")
    bases = [Path(xdg)] if xdg else []
    bases += [Path.home() / ".cache", Path(tempfile.gettempdir())]
    for base in bases:
        d = base / "ssmr-mj" / name
        if _writable(d):
            _prune(d.parent, d)
            return d
    return None


_CACHE = cache_dir()


def _check_settings(opts: dict) -> None:
    if numba.config.DISABLE_JIT:
        return
    if getattr(numba.config, "USING_SVML", False):
        raise KernelSettingsError(
            "numba is using Intel SVML (icc_rt is installed), which makes a robot's result depend "
            "on its lane in a batch: set NUMBA_DISABLE_INTEL_SVML=1 before Python starts"
        )
    if opts.get("fastmath") or opts.get("error_model") != "numpy":
        raise KernelSettingsError(
            f"a kernel needs fastmath=False and error_model='numpy', got {opts['fastmath']!r}, "
            f"{opts['error_model']!r}"
        )


@contextlib.contextmanager
def _project_cache(cached: bool) -> Iterator[None]:
    """numba's cache folder set to the project's (``_CACHE``) while a kernel is made, where it
    is cached: numba's cache locator reads ``numba.config.CACHE_DIR`` then, and only then."""
    saved = numba.config.CACHE_DIR
    if _CACHE is not None and cached:
        numba.config.CACHE_DIR = str(_CACHE)
    try:
        yield
    finally:
        numba.config.CACHE_DIR = saved


def kernel(fn=None, **options):
    """``numba.njit`` with cache, nogil, IEEE math and numpy's error model; as ``@kernel`` or
    ``@kernel(inline="always")``. The cache is the project's folder (:func:`cache_dir`), given to
    numba for this kernel alone.

    Raises:
        KernelSettingsError: numba uses Intel SVML, or ``fastmath``/``error_model`` were changed.
    """
    opts = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy", **options}
    _check_settings(opts)

    def make(f):
        with _project_cache(opts["cache"]):
            d = numba.njit(**opts)(f)
        KERNELS.append(d)
        return d

    return make if fn is None else make(fn)


def native_callback(signature):
    """``numba.cfunc(signature)`` with the settings of :func:`kernel` (cache in the project's
    folder, IEEE math, numpy's error model): a C function for a library to call (MuJoCo's
    ``mjcb_control``), compiled or loaded from the cache when made."""
    opts = {"cache": True, "nopython": True, "fastmath": False, "error_model": "numpy"}
    _check_settings(opts)

    def make(f):
        with _project_cache(True):
            return numba.cfunc(signature, **opts)(f)

    return make


def cache_is_cold(folder: Path | None = None) -> bool:
    """Whether the kernels' cache holds fewer than half of the kernels defined so far (``KERNELS``):
    numba's index files (``*.nbi``, one per cached kernel) under ``folder`` (default: the cache
    folder in use). A cheap look at the folder, nothing is compiled; False when kernels run as
    plain Python (``NUMBA_DISABLE_JIT=1``) or no cache folder is known."""
    if numba.config.DISABLE_JIT:
        return False
    if folder is None and _CACHE is None:
        return False  # numba's default: beside each source file; not looked for
    folder = Path(folder if folder is not None else _CACHE)
    # below the folder numba keeps one subfolder per source folder
    indexed = sum(1 for _ in folder.rglob("*.nbi")) if folder.is_dir() else 0
    return indexed < max(1, len(KERNELS) // 2)


def cold_cache_notice() -> str | None:
    """The line to say before a run whose kernels are about to compile (``cache_is_cold``), else
    None."""
    if not cache_is_cold():
        return None
    return (
        "compiling the numba kernels first (once after an install or an edit of the source, "
        f"about {COMPILE_ESTIMATE}); later runs load them from the cache"
    )


class CompileTime:
    """What ``compile_timer`` measured: ``seconds`` [s] numba held its compiler lock (compiling
    kernels, or loading them from the cache) while the timer was open."""

    def __init__(self) -> None:
        self.seconds = 0.0


class _Timing(_event.Listener):
    """Sums the outermost spans of numba's compiler lock (it is re-entered by nested compiles)."""

    def __init__(self, out: CompileTime) -> None:
        self.out = out
        self.depth = 0
        self.t0 = 0.0

    def on_start(self, event) -> None:
        if self.depth == 0:
            self.t0 = time.perf_counter()
        self.depth += 1

    def on_end(self, event) -> None:
        self.depth -= 1
        if self.depth == 0:
            self.out.seconds += time.perf_counter() - self.t0


@contextlib.contextmanager
def compile_timer() -> Iterator[CompileTime]:
    """Measure the time numba spends compiling or loading kernels inside the block [s]."""
    out = CompileTime()
    listener = _Timing(out)
    _event.register("numba:compiler_lock", listener)
    try:
        yield out
    finally:
        _event.unregister("numba:compiler_lock", listener)
