"""numba for forksim's compiled code: one decorator (`njit`), its on-disk cache, named indices.

The cache. numba's `cache=True` keys each compiled function on its own source file only:
a kernel whose callee in another file was edited would load the old machine code (numba's
"Notes on caching": cache invalidation does not follow symbols defined in other files).
So every forksim function compiled through `njit` is cached in a directory of its own,
named by a digest of all the source files that hold compiled code (`COMPILED_SOURCES`, and
the numba version): an edit in any of them gives a fresh, empty directory. Nothing is ever
deleted, so two processes may compile and load at once: numba writes each cache file under
a temporary name and renames it into place, and treats a missing or superseded entry as a
cache miss (its documented behaviour), so a reader never sees half a file.

Where: `forksim-<digest>` under NUMBA_CACHE_DIR when that is set (numba's documented cache
location setting), else under the user's cache directory ($XDG_CACHE_HOME, or ~/.cache,
then `forksim/`), else under the system's temporary directory; the first of them that can
be written. Where none can (a read-only install in a sandbox, no home and no usable
temporary directory), functions compile in memory on first use, as without caching, and
nothing is written. `cache_location()` says which. The directory is given to numba by
setting `numba.config.CACHE_DIR` (the runtime value of NUMBA_CACHE_DIR) for the moment each
forksim function is decorated, and restoring it.

Damaged entries. numba stores each entry as pickles (an index file `.nbi`, a data file
`.nbc`) and treats a missing file as a cache miss, but a cut or overwritten one makes the
call that loads it raise (pickle's UnpicklingError, EOFError...). So before the first
function is decorated, `cache_location()` reads every entry's opcodes (pickletools, which
runs none of them) and renames an entry whose bytes are not whole pickles to
`<name>.damaged-<random>`, beside it: numba then compiles and writes that function afresh,
quietly, and the damaged file is kept. Damage that still reaches numba (a well-formed pickle
of the wrong thing) becomes one KernelCacheError naming the folder and what to do
(`cache_damage`, used by the CLI and the damper registry's probe).

What numba's entries depend on, beyond the digest: the folder each compiled source sits in
(numba keeps one subfolder per source folder path, so two installs of the same forksim share
`forksim-<digest>` but not its entries), the source files' modification times and sizes
(older numba releases stamp each entry with them; 0.68.1 with a digest of the file), the
Python version and the CPU it compiles for. `install_key()` digests them, for code that must
know whether this installation's entries are there (the ride's "kernels compiled" stamp,
forksim.bike.ride).

Named indices. Compiled code reads packed arrays by index; `named_indices` turns a tuple of
field names into a namedtuple of their positions, which numba folds into constants, so a
layout is written once, as names (`TIRE = named_indices("Tire", TIRE_FIELDS)`, then
`row[TIRE.front_normal_n]`).
"""

from __future__ import annotations

import collections
import functools
import hashlib
import importlib.resources
import inspect
import io
import logging
import os
import pathlib
import pickletools
import sys
import tempfile
import threading
import uuid

import numba

from forksim.errors import ForksimError

#: Every forksim source file with functions compiled through `njit` (package-relative).
#: `njit` refuses a function from a file not listed here, so the digest cannot miss one.
COMPILED_SOURCES = (
    "jit.py",
    "damper/model.py",
    "damper/integrate.py",
    "damper/auto.py",
    "fork/springs.py",
    "fork/friction.py",
    "fork/bumper.py",
    "fork/coupling.py",
    "bike/tire.py",
    "bike/controllers.py",
    "bike/kernel.py",
)

_decorating = threading.Lock()


def _package_dir() -> pathlib.Path:
    return pathlib.Path(str(importlib.resources.files("forksim"))).resolve()


@functools.cache
def sources_digest() -> str:
    """sha256 (hex, 16 digits) of COMPILED_SOURCES' contents and the numba version."""
    h = hashlib.sha256(numba.__version__.encode())
    root = importlib.resources.files("forksim")
    for rel in COMPILED_SOURCES:
        h.update(rel.encode() + b"\0")
        try:
            h.update(root.joinpath(rel).read_bytes())
        except OSError:
            h.update(b"<unreadable>")
    return h.hexdigest()[:16]


def _writable_dir(path: pathlib.Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()   # what numba itself checks before caching
        return True
    except OSError:
        return False


def _cache_bases() -> list[pathlib.Path]:
    """Where forksim's cache folder may go, in order (module docstring); a place that cannot even
    be named (no home directory, no usable temporary directory) is left out."""
    bases = []
    if numba.config.CACHE_DIR:   # NUMBA_CACHE_DIR, as numba read it
        bases.append(pathlib.Path(numba.config.CACHE_DIR))
    xdg = os.environ.get("XDG_CACHE_HOME")
    try:
        bases.append(pathlib.Path(xdg) / "forksim" if xdg else pathlib.Path.home() / ".cache" / "forksim")
    except RuntimeError:        # "Could not determine home directory"
        pass
    try:
        tmp = tempfile.gettempdir()
    except OSError:             # FileNotFoundError: "No usable temporary directory found in [...]"
        return bases
    bases.append(pathlib.Path(tmp) / f"forksim-{os.getuid() if hasattr(os, 'getuid') else 0}")
    return bases


@functools.cache
def cache_location() -> str | None:
    """The directory forksim's compiled functions are cached in, or None (compiled in memory);
    its damaged entries are set aside first (module docstring)."""
    name = f"forksim-{sources_digest()}"
    for base in _cache_bases():
        if _writable_dir(base / name):
            _set_damaged_entries_aside(base / name)
            return str(base / name)
    return None


def whole_pickles(data: bytes) -> bool:
    """Whether `data` is one or more complete pickles back to back, to its last byte (how numba
    writes a cache entry), judged from the opcodes alone: nothing in it is run or imported."""
    stream = io.BytesIO(data)
    try:
        while True:
            for _ in pickletools.genops(stream):    # to the pickle's STOP, or raises
                pass
            if stream.tell() == len(data):
                return True
    except Exception:   # noqa: BLE001 -- garbage raises ValueError, UnicodeDecodeError, ... (cut: ValueError)
        return False


def _set_damaged_entries_aside(folder: pathlib.Path) -> None:
    """Rename every numba entry (`.nbi`, `.nbc`) under `folder` that is not whole pickles to
    `<name>.damaged-<random>`: numba then compiles that function afresh. Measured: 17 ms of CPU
    (best of 7) for the 119 entries (5.2 MB) a ride and `paper` leave. A file another process
    replaces meanwhile is at worst set aside whole (a cache miss, compiled again); nothing is
    deleted."""
    try:
        subfolders = [e.path for e in os.scandir(folder) if e.is_dir(follow_symlinks=False)]
    except OSError:
        return
    for sub in subfolders:
        try:
            entries = [e.path for e in os.scandir(sub) if e.name.endswith((".nbi", ".nbc")) and e.is_file()]
        except OSError:
            continue
        for path in entries:
            try:
                with open(path, "rb") as f:
                    data = f.read()
                if not whole_pickles(data):
                    os.rename(path, f"{path}.damaged-{uuid.uuid4().hex[:8]}")
                    logging.getLogger(__name__).info("set a damaged numba cache entry aside: %s", path)
            except OSError:     # gone meanwhile (another process set it aside), or unreadable
                continue


@functools.cache
def install_key() -> str:
    """sha256 (hex, 16 digits) of what this installation's numba entries depend on beyond
    sources_digest() (module docstring): the compiled sources' folder as numba sees it, their
    modification times and sizes, the Python version, numba's target and CPU."""
    import llvmlite.binding as llvm

    root = importlib.resources.files("forksim")
    h = hashlib.sha256(os.path.abspath(str(root)).encode() + b"\0")
    for rel in COMPILED_SOURCES:
        try:
            st = os.stat(root.joinpath(rel))
            h.update(f"{rel}:{st.st_mtime_ns}:{st.st_size}\0".encode())
        except OSError:
            h.update(f"{rel}:<unreadable>\0".encode())
    for part in (sys.version, sys.implementation.cache_tag, llvm.get_process_triple(),
                 numba.config.CPU_NAME or llvm.get_host_cpu_name(),
                 numba.config.CPU_FEATURES or llvm.get_host_cpu_features().flatten()):
        h.update(str(part).encode() + b"\0")
    return h.hexdigest()[:16]


class KernelCacheError(ForksimError):
    """numba raised while reading an entry of forksim's cache folder `folder`: damaged in a way
    the check before loading cannot see. cause: what numba raised ("ValueError: ...")."""

    def __init__(self, folder: str, cause: str):
        self.folder, self.cause = folder, cause
        super().__init__(f"{folder}: numba's cache of compiled kernels is damaged ({cause}): delete that folder "
                         f"and run again (the kernels are compiled afresh)")


#: The module numba reads and writes its cache entries in (its frames on a traceback say so).
_NUMBA_CACHING = "numba.core.caching"


def cache_damage(exc: BaseException) -> Exception | None:
    """What to raise instead of `exc` when numba raised it reading or writing forksim's cache (a
    frame of numba's caching module on its traceback): an OSError as it is (the OS's answer, a
    full disk or a folder made read-only, which names its file), anything else as the
    KernelCacheError of forksim's cache folder. None when it is not numba's cache's doing."""
    tb = exc.__traceback__
    while tb is not None and tb.tb_frame.f_globals.get("__name__") != _NUMBA_CACHING:
        tb = tb.tb_next
    where = cache_location()
    if tb is None or where is None or not isinstance(exc, Exception):
        return None
    if isinstance(exc, OSError):
        return exc
    return KernelCacheError(where, f"{type(exc).__name__}: {exc}")


def _check_listed(fn) -> None:
    try:
        rel = pathlib.Path(inspect.getfile(fn)).resolve().relative_to(_package_dir())
    except ValueError:
        return  # not forksim's own code (a test or a user's module): cached beside ours
    if rel.as_posix() not in COMPILED_SOURCES:
        raise RuntimeError(f"forksim.jit: {rel.as_posix()} compiles {fn.__qualname__} but is not in "
                           f"forksim.jit.COMPILED_SOURCES (its edits would not reach the cache)")


def njit(fn=None, /, **options):
    """numba.njit(**options), cached as the module docstring says. `@njit` or `@njit(...)`."""
    if fn is None:
        return lambda f: njit(f, **options)
    _check_listed(fn)
    where = cache_location()
    if where is None:
        return numba.njit(**options)(fn)
    with _decorating:
        saved = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = where
        try:
            return numba.njit(cache=True, **options)(fn)
        finally:
            numba.config.CACHE_DIR = saved


def named_indices(typename: str, fields: tuple[str, ...]):
    """A namedtuple of the positions of `fields` (0, 1, ...): a packed layout, by name."""
    if len(set(fields)) != len(fields):
        raise ValueError(f"{typename}: field names repeat in {fields}")
    return collections.namedtuple(typename, fields)(*range(len(fields)))
