"""The C tick kernel's shared library: found in the installed package, checked, loaded, run on threads.

The kernel (``envs/native/leg_ticks.c``) is compiled when the package is built
(``setup.py``: the optional extension ``vllsa_gym.envs._leg_ticks``, a plain
shared library in an extension's name), so a wheel carries it and nothing is
compiled or written at run time.  :func:`load_kernel` loads it with ctypes and
hands it ``mj_step``'s address from the mujoco library that the ``mujoco``
module has loaded (the kernel does not link libmujoco).  It refuses a library

* built from other sources than the installed ``leg_ticks.c`` and the current
  slot layout (``native_tick.layout_header``): the digest :func:`source_digest`
  that ``setup.py`` compiled in differs, as after an edit without a rebuild;
* compiled against other mujoco headers than the loaded mujoco's version (the
  kernel reads ``mjData`` fields).

Where no usable kernel is present (no compiler at install, a refused library),
:func:`kernel_available` warns once, at the user's line, and the envs tick in
Python.  :func:`run_batch` spreads a vector env's rows over a thread pool: ctypes
releases the GIL for the length of each C call.

The ``mujoco`` module installs a C timer callback (``mjcb_time``) at import, and
every ``mj_step`` then reads the clock at each of its stages for ``mjData.timer``
(``mujoco.set_mjcb_time(None)`` restores that default rather than clearing it).
For the kernel's steps that is a fifth of a boom tick and statistics nobody reads,
so :func:`stage_timers_paused` clears the callback for the length of each kernel
call and puts it back afterwards: the env's own ``mjData.timer`` stays zero, every
other MuJoCo call of the process keeps its timers (bar one that runs on another
thread while a kernel call is in flight).

The module's top level uses the standard library only: ``setup.py`` loads it by
file for :func:`source_digest`.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import itertools
import os
import sys
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

KERNEL_MODULE = "vllsa_gym.envs._leg_ticks"
"""The extension name the kernel's library is built under (``setup.py``)."""
SOURCE = Path(__file__).resolve().parent / "native" / "leg_ticks.c"
"""The kernel's C source, installed with the package."""
CHUNKS_PER_THREAD = 4
"""Row chunks per thread of a batch call: a thread that finishes early takes the next chunk."""
_INTERNAL = ("vllsa_gym", "gymnasium")  # packages whose frames a warning skips to reach the user's line


def source_digest(source: str, header: str) -> int:
    """A 64-bit digest of the kernel's C source and its ``layout.h`` text (newlines as ``\\n``)."""
    digest = hashlib.sha256()
    for text in (source, header):
        digest.update(text.replace("\r\n", "\n").encode())
        digest.update(b"\0")
    return int.from_bytes(digest.digest()[:8], "little")


def mujoco_library_path() -> Path:
    """The MuJoCo shared library in the ``mujoco`` package: ``libmujoco.so.*`` (Linux),
    ``libmujoco.*.dylib`` (macOS) or ``mujoco.dll`` (Windows).  Raises RuntimeError if absent."""
    import mujoco

    folder = Path(mujoco.__file__).resolve().parent
    pattern = {"win32": "mujoco.dll", "darwin": "libmujoco*.dylib"}.get(sys.platform, "libmujoco.so*")
    found = sorted(folder.glob(pattern)) or sorted(folder.rglob(pattern))
    if not found:
        raise RuntimeError(f"no {pattern} in the mujoco package at {folder}")
    return found[0]


def kernel_path() -> Path | None:
    """The installed kernel library's file, or None where the package was built without it."""
    spec = importlib.util.find_spec(KERNEL_MODULE)
    return None if spec is None or not spec.origin else Path(spec.origin)


def open_library(path: Path) -> ctypes.CDLL:
    """Load the kernel library at ``path``, check it against these sources and the loaded mujoco,
    and give it ``mj_step``.  Raises RuntimeError naming what is wrong and how to rebuild."""
    import mujoco

    from vllsa_gym.envs.native_tick import layout_header

    rebuild = "reinstall vllsa-gym to rebuild it (pip install ., or pip install -e . in a checkout)"
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as err:
        raise RuntimeError(f"the kernel library {path} does not load ({err}); {rebuild}") from err
    lib.vllsa_source_digest.restype = ctypes.c_ulonglong
    if lib.vllsa_source_digest() != source_digest(SOURCE.read_text(), layout_header()):
        raise RuntimeError(f"the kernel library {path} was built from other sources than {SOURCE.name} and "
                           f"the slot layout of this version; {rebuild}")
    built_for = lib.vllsa_mujoco_version()
    if built_for != mujoco.mj_version():
        raise RuntimeError(f"the kernel library {path} was built for mujoco version code {built_for}, the "
                           f"loaded mujoco is {mujoco.mj_version()} ({mujoco.__version__}); {rebuild}")
    mujoco_lib = ctypes.CDLL(str(mujoco_library_path()))  # the library the mujoco module loaded: same handle
    _TIMER.append(ctypes.c_void_p.in_dll(mujoco_lib, "mjcb_time"))
    lib.vllsa_init.restype = None
    lib.vllsa_init.argtypes = [ctypes.c_void_p]
    lib.vllsa_init(ctypes.cast(mujoco_lib.mj_step, ctypes.c_void_p))
    lib.vllsa_leg_ticks.restype = ctypes.c_int
    lib.vllsa_leg_ticks.argtypes = [ctypes.c_void_p] * 7 + [ctypes.c_int] * 3
    lib.vllsa_leg_ticks_batch.restype = None
    lib.vllsa_leg_ticks_batch.argtypes = [ctypes.c_void_p] * 8 + [ctypes.c_int] * 3
    return lib


_KERNEL: list = []  # the loaded library, or the RuntimeError of the one try
_TIMER: list = []  # libmujoco's mjcb_time variable, once the kernel is loaded
_timer_lock = threading.Lock()
_timer_users = [0, None]  # kernel calls in flight in this process, the callback they paused


@contextmanager
def stage_timers_paused():
    """MuJoCo's stage timer callback ``mjcb_time`` cleared while the block runs, restored when the last
    of the blocks in flight (on any thread) ends; nothing to do before the kernel is loaded."""
    if not _TIMER:
        yield
        return
    slot = _TIMER[0]
    with _timer_lock:
        if _timer_users[0] == 0:
            _timer_users[1], slot.value = slot.value, None
        _timer_users[0] += 1
    try:
        yield
    finally:
        with _timer_lock:
            _timer_users[0] -= 1
            if _timer_users[0] == 0:
                slot.value = _timer_users[1]


def load_kernel() -> ctypes.CDLL:
    """The kernel's library, loaded once per process: ``vllsa_leg_ticks`` for one leg,
    ``vllsa_leg_ticks_batch`` for many.  Raises RuntimeError where there is none or it is refused
    (tried once: the error is kept, not retried for every env)."""
    if not _KERNEL:
        path = kernel_path()
        try:
            if path is None:
                raise RuntimeError("this install of vllsa-gym has no compiled kernel (it was built without a "
                                   "working C compiler; install one and reinstall vllsa-gym)")
            _KERNEL.append(open_library(path))
        except RuntimeError as err:
            _KERNEL.append(err)
    if isinstance(_KERNEL[0], RuntimeError):
        raise _KERNEL[0]
    return _KERNEL[0]


_warned: set[str] = set()


def kernel_available(required: bool | None) -> bool:
    """Whether the kernel is loaded (loading it once); where it is not, raise its RuntimeError when
    ``required``, else warn once per message, at the user's line, and give False."""
    try:
        load_kernel()
        return True
    except RuntimeError as err:
        if required:
            raise
        if str(err) not in _warned:
            _warned.add(str(err))
            warnings.warn(f"the native tick is unavailable, the env ticks in Python (about 4x slower): {err}",
                          RuntimeWarning, stacklevel=_user_stacklevel())
        return False


def _user_stacklevel() -> int:
    """The stacklevel for a ``warnings.warn`` in this function's caller that names the first frame outside
    vllsa_gym and gymnasium: the user's line that made the env."""
    frame, level = sys._getframe(1), 1  # the caller, which stacklevel=1 names
    while frame.f_back is not None and frame.f_globals.get("__name__", "").split(".")[0] in _INTERNAL:
        frame, level = frame.f_back, level + 1
    return level


_POOLS: dict[int, ThreadPoolExecutor] = {}  # worker count -> pool, of this process (cleared in a fork's child)
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_POOLS.clear)


def run_batch(models, datas, cfg, st, out, noise, n_ticks, modes, nthread: int) -> None:
    """``vllsa_leg_ticks_batch`` over every row, on up to ``nthread`` threads (the caller's included).

    The rows (axis 0 of each array: MjModel / MjData addresses, cfg, st, out, noise or None, ticks and
    mode per row) go in chunks of consecutive rows, each chunk one C call; threads take the next chunk
    as they finish.  Rows share nothing, so the result does not depend on the threads.
    """
    kernel = load_kernel()
    arrays = (models, datas, cfg, st, out, noise, n_ticks, modes)
    rows = len(n_ticks)
    noise_stride = 0 if noise is None else noise[0].size
    nthread = max(1, min(nthread, rows))
    size = max(1, -(-rows // (nthread * CHUNKS_PER_THREAD)) if nthread > 1 else rows)  # rows per chunk
    starts = range(0, rows, size)
    taken = itertools.count()  # next() of a count is atomic under the GIL

    def work() -> None:
        for k in taken:
            if k >= len(starts):
                return
            a = starts[k]
            kernel.vllsa_leg_ticks_batch(*(None if x is None else x.ctypes.data + a * x.strides[0] for x in arrays),
                                         min(size, rows - a), out.shape[1], noise_stride)

    with stage_timers_paused():
        helpers = [] if nthread == 1 else [_pool(nthread - 1).submit(work) for _ in range(nthread - 1)]
        work()
        for future in helpers:
            future.result()


def _pool(workers: int) -> ThreadPoolExecutor:
    if workers not in _POOLS:
        _POOLS[workers] = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="vllsa-kernel")
    return _POOLS[workers]


__all__ = ["KERNEL_MODULE", "SOURCE", "kernel_available", "kernel_path", "load_kernel", "mujoco_library_path",
           "open_library", "run_batch", "source_digest", "stage_timers_paused"]
