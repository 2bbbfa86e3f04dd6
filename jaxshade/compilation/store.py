"""Lowered programs stored between processes: traced and lowered by the first process only.

JAX's persistent compilation cache (:mod:`jaxshade.compilation.cache`) keeps *compiled* XLA
programs, but a new process must still trace the Python function to a jaxpr and lower it to
StableHLO before it can look the compiled program up. For a fit's solver step that is most
of a warm-cache run (seconds, in every process; ``experiments/time_to_answer.py``). This
store keeps the lowered program itself — ``jax.export``'s serialized StableHLO — in the
``programs/`` folder beside the compiled ones, so a later process deserializes it and goes
straight to the (cached) compile.

It is on exactly when the compilation cache is (:func:`enable_compilation_cache` calls
:func:`use_folder`); library code that never enables the cache stores nothing.

**Keys.** A program is stored under the SHA-256 of: its name; the ``repr`` of the caller's
*static* object (what the traced function closes over: a render spec, a solver, a selection);
the argument tree's structure, shapes and dtypes; the x64 flag and the backend; the versions
of jax, jaxlib, equinox, lineax and optimistix; and a hash of jaxshade's own source files
(an edited jaxshade never reads an older program). A static key must identify the
computation: it is a ``repr``, so it must hold no arrays (their ``repr`` hides values —
callers pass only hashable, array-free objects, as for the in-process caches), no object
addresses (``" at 0x"``: not stable across processes), and only values, classes and
module-level functions of the packages the key pins (jaxshade, jax, equinox, lineax,
optimistix, numpy): a lambda, a local function or a user's own class could change without
the key seeing it. Such a program is simply not stored (:func:`stored` returns ``None``: the
caller traces as usual). Any failure to export, read or deserialize also falls
back to tracing; a stored file is never trusted over a fresh trace except by its key.

**Compiled executables beside them.** A lowered program still costs a new process its
lowering (the exported module to XLA: 0.3 s for the cube-on-floor image) and the persistent
cache's read and key (hashing the module). So once a program is compiled, its executable is
stored too (``jax.experimental.serialize_executable``, ``SUFFIX_EXECUTABLE``), and a later
process loads that directly: nothing is traced, lowered or hashed. An executable is specific
to its machine, so its key adds to the program's: the compile options
(:func:`jaxshade.compilation.options.options_key`), ``XLA_FLAGS``, the backend's platform version
and device kind, and the host CPU's model and feature flags (a cache folder shared by
machines of other CPUs never hands one an executable built for another). An executable that
does not load, or arguments of other types than it was compiled for, fall back to the lowered
program. A program with custom calls (LAPACK) gets no executable: see
:func:`_save_executable`; nor does one this process read from the persistent cache instead of
compiling it (XLA:CPU would serialise it without its kernels: see :func:`_caller`).

**Read ahead.** Loading an executable (XLA rebuilding it) takes 0.2-0.4 s of a warm render,
but runs without the GIL: a command run again starts reading the executables its command
line used last time in a thread, while it computes the rest (:func:`prefetch`,
:mod:`jaxshade.compilation.prefetch`); the store takes such a result only for the file its own
key names.

**Outputs** of a stored program are a flat tuple of arrays; callers rebuild their structure.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import pickle
import platform
import re
import threading
import types
import zlib
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..io.atomic import atomic_write_bytes
from . import prefetch as program_prefetch
from .folder import folder, source_hash, versions
from .folder import use_folder as use_folder  # the store's switch (enable_compilation_cache)
from .options import jit as xla_jit

SUFFIX = ".jaxexport"
SUFFIX_EXECUTABLE = ".xlaexec"
# "exported", "loaded", "unstable", "failed"; "executable_saved", "executable_loaded" (of
# them "executable_prefetched": read ahead by a thread), "executable_failed",
# "executable_refused", "executable_not_compiled_here", "executable_broken": observed by tests
STATS: Counter = Counter()
_MEMO: dict[str, Callable] = {}
# _LOCK guards the two dicts; each key's own lock is held while its program is read or made,
# so one thread's compile never waits on another's of a different program (a fit compiles
# the eye's layer in a thread while it traces its solver: ``fitting.refresh``), and two threads
# asking for one program make it once.
_LOCK = threading.Lock()
_KEY_LOCKS: dict[str, threading.Lock] = {}


def clear_memo() -> None:
    """Forget the programs this process has loaded (the files stay)."""
    with _LOCK:
        _MEMO.clear()


def _avals(leaves: Sequence[Any]) -> list:
    import jax
    import jax.numpy as jnp

    return [jax.ShapeDtypeStruct(jnp.shape(x), jnp.result_type(x)) for x in leaves]


# Packages whose code is pinned by the key (versions, jaxshade's source hash): a static key
# may hold their classes and module-level functions; anything else may change unseen.
_PINNED = frozenset({"jaxshade", "jax", "jaxlib", "equinox", "lineax", "optimistix", "numpy",
                     "builtins"})  # fmt: skip


def _pinned(obj: Any, depth: int = 0) -> bool:
    """Whether everything reachable from ``obj`` (tuples, lists, dicts, dataclass fields,
    partials) is a value, a class or a module-level function of a pinned package. A lambda
    or a local function (``<`` in its qualified name) may close over anything: refused."""
    if depth > 50:
        return False
    if isinstance(obj, (str, bytes, int, float, complex, bool, type(None))):
        return True
    if isinstance(obj, functools.partial):
        return all(_pinned(x, depth + 1) for x in (obj.func, obj.args, obj.keywords))
    if isinstance(obj, (types.FunctionType, types.BuiltinFunctionType, type)):
        module = (getattr(obj, "__module__", None) or "").split(".")[0]
        return module in _PINNED and "<" not in getattr(obj, "__qualname__", "<")
    if isinstance(obj, (tuple, list, frozenset, set)):
        return all(_pinned(x, depth + 1) for x in obj)
    if isinstance(obj, dict):
        return all(_pinned(k, depth + 1) and _pinned(v, depth + 1) for k, v in obj.items())
    if not _pinned(type(obj), depth + 1):
        return False
    vouch = getattr(type(obj), "__program_store_pinned__", None)
    if vouch is not None:  # an object whose repr names all it does (e.g. a Selection)
        return bool(vouch(obj))
    if dataclasses.is_dataclass(obj):  # equinox Modules are dataclasses
        return all(_pinned(getattr(obj, f.name, None), depth + 1)
                   for f in dataclasses.fields(obj))  # fmt: skip
    return True  # a pinned package's own object (a PyTreeDef, a dtype, an enum item)


def program_key(name: str, static: Any, args: Any) -> str | None:
    """The store's key of ``name`` traced at ``args`` (a pytree of arrays) with what
    ``static`` describes (its ``repr``); ``None`` when the key would not be stable across
    processes or would not pin the computation (see the module docstring)."""
    import jax
    import jax.tree_util as jtu

    if not _pinned(static):
        return None
    leaves, treedef = jtu.tree_flatten(args)
    text = "\n".join([
        name, repr(static), str(treedef),
        ";".join(f"{a.shape}{a.dtype}" for a in _avals(leaves)),
        f"x64={jax.config.jax_enable_x64}", jax.default_backend(), versions(), source_hash(),
    ])  # fmt: skip
    if " at 0x" in text:
        return None
    return hashlib.sha256(text.encode()).hexdigest()


def stored(
    name: str, fn: Callable[..., Sequence[Any]], static: Any, args: Sequence[Any]
) -> Callable[..., tuple] | None:
    """A jitted callable running ``fn(*args)``'s program from the store, or ``None`` when the
    store is off or the key is not stable (the caller then traces ``fn`` itself).

    ``fn`` must return a flat tuple (or list) of arrays; the returned callable takes arguments
    of the same structure, shapes and dtypes as ``args`` and returns a tuple. The first
    process to ask traces, lowers and stores the program (``STATS["exported"]``); later
    processes read it (``STATS["loaded"]``). Within a process it is loaded once.
    """
    where = folder()
    if where is None:
        return None
    import jax

    key = program_key(name, static, args)
    if key is None:
        STATS["unstable"] += 1
        return None
    with _LOCK:
        hit = _MEMO.get(key)
        if hit is not None:
            return hit
        lock = _KEY_LOCKS.setdefault(key, threading.Lock())
    with lock:
        hit = _MEMO.get(key)  # made by another thread while this one waited
        if hit is not None:
            return hit
        path = where / f"{name}-{key[:40]}{SUFFIX}"
        binary = where / f"{name}-{executable_key(key)[:40]}{SUFFIX_EXECUTABLE}"
        example = jax.tree_util.tree_leaves(tuple(args))

        def lowered(store_at: Path | None) -> Callable | None:
            """The lowered program (read, else exported), its executable stored at
            ``store_at`` when compiled here."""
            return _load(path, example, store_at) or _export(path, fn, args, example, store_at)

        call = _load_executable(binary, lambda: lowered(None)
                                or (lambda *a: tuple(xla_jit(fn)(*a))))  # fmt: skip
        if call is None:
            call = lowered(binary)
        if call is not None:
            with _LOCK:
                _MEMO[key] = call
        return call


@functools.cache
def _host() -> str:
    """What an executable compiled here depends on beyond its program: the backend's platform
    version and device kind and the CPU's model and feature flags (Linux: ``/proc/cpuinfo``;
    elsewhere ``platform``'s description, less precise but never wrongly equal across an
    architecture)."""
    import jax

    device = jax.devices()[0]
    cpu = f"{platform.machine()};{platform.processor()}"
    try:
        with open("/proc/cpuinfo") as f:
            lines = f.read().splitlines()
        cpu += ";" + ";".join(sorted({ln.split(":", 1)[1].strip() for ln in lines
                                     if ln.split(":")[0].strip() in ("model name", "flags")}))
    except OSError:
        pass
    return f"{device.client.platform_version};{device.device_kind};{cpu}"


def executable_key(key: str) -> str:
    """The key of program ``key``'s compiled executable on this machine, with this setting
    of the compile options (see the module docstring)."""
    from .options import options_key

    text = "\n".join([key, repr(options_key()), os.environ.get("XLA_FLAGS", ""), _host()])
    return hashlib.sha256(text.encode()).hexdigest()


def read_executable(path: Path) -> Any:
    """The compiled executable stored at ``path``, loaded (OSError when there is none; any
    other exception when it does not load). Runs without the GIL for most of its time (XLA
    rebuilding the executable): :mod:`jaxshade.compilation.prefetch` calls it from a thread."""
    from jax.experimental import serialize_executable

    blob, in_tree, out_tree = pickle.loads(zlib.decompress(path.read_bytes()))
    return serialize_executable.deserialize_and_load(blob, in_tree, out_tree)


def hint_path(tag: str) -> Path | None:
    """Where the read-ahead's hint of ``tag`` (a command line) lives in the store's folder
    (``None`` when the store is off): keyed by the tag, jaxshade's source and the pinned
    libraries (another version needs other executables) and the XLA settings from the
    environment (they name other files)."""
    where = folder()
    if where is None:
        return None
    text = "\n".join([tag, versions(), source_hash(), os.environ.get("JAXSHADE_XLA", ""),
                      os.environ.get("XLA_FLAGS", "")])  # fmt: skip
    key = hashlib.sha256(text.encode()).hexdigest()
    return where / f"hint-{key[:40]}{program_prefetch.SUFFIX_HINT}"


def prefetch(tag: str) -> int:
    """Read ahead, in a background thread, the executables that the last process with
    ``tag`` (a command line) used (:mod:`jaxshade.compilation.prefetch`); nothing when the store
    is off. Returns how many reads were started."""
    hint = hint_path(tag)
    return 0 if hint is None else program_prefetch.begin(hint, read_executable)


def _load_executable(path: Path, lowered: Callable[[], Callable]) -> Callable | None:
    """The executable stored at ``path`` as a callable, or ``None`` when there is none or it
    does not load; ``lowered()`` makes the lowered program's callable, used (once) for
    arguments of other types than the executable's."""
    aot = program_prefetch.take(path)  # read ahead by a thread (a command run again)
    if aot is not None:
        STATS["executable_prefetched"] += 1
    else:
        try:
            aot = read_executable(path)
        except OSError:
            return None
        except Exception:  # interrupted or foreign writer, another jaxlib's format: lower again
            STATS["executable_failed"] += 1
            return None
    STATS["executable_loaded"] += 1
    program_prefetch.note_used(path)
    fallback: list[Callable] = []  # the lowered program, once the executable is left
    ran: list[bool] = []

    def call(*args):
        import jax
        import jax.tree_util as jtu

        leaves = jtu.tree_leaves(tuple(args))
        if not fallback:
            try:
                out = tuple(aot(*leaves))
                if not ran:  # a broken executable fails on its first run, maybe only when
                    jax.block_until_ready(out)  # its results are read: wait for them once
                    ran.append(True)
                return out
            except TypeError:  # other argument types (e.g. weak types): the lowered program
                fallback.append(lowered())
            except Exception:  # noqa: BLE001 - jax.errors.JaxRuntimeError, e.g. a kernel
                if ran:  # missing from the executable: on its first run only, the lowered
                    raise  # program instead (a pure function: running it again is safe)
                STATS["executable_broken"] += 1
                path.unlink(missing_ok=True)
                fallback.append(lowered())
        return fallback[0](*args)

    return call


_HITS = threading.local()


def _count_hit(name: str, **kwargs) -> None:
    if name == "/jax/compilation_cache/cache_hits":
        _HITS.n = getattr(_HITS, "n", 0) + 1


@functools.cache
def _listen() -> None:
    import jax

    jax.monitoring.register_event_listener(_count_hit)


def _cache_hits() -> int:
    """The persistent compilation cache's hits in this thread so far (JAX reports each as a
    monitoring event, in the compiling thread). Only whether the count changes matters, so a
    listener registered twice by a race would do no harm."""
    _listen()
    return getattr(_HITS, "n", 0)


def _save_executable(path: Path | None, aot: Any) -> None:
    """Store compiled ``aot`` at ``path`` (nothing when ``path`` is ``None``, or when this
    executable cannot be serialized: it is then compiled, or read from the cache, again)."""
    if path is None:
        return
    from jax.experimental import serialize_executable

    try:
        # A custom call (LAPACK's QR in a Levenberg–Marquardt step) is set up by the backend
        # while *lowering* a program that uses it; an executable loaded without any lowering
        # would call an uninitialised LAPACK (measured: a segmentation fault). Such programs
        # keep the lowered form only.
        if "custom_call_target=" in aot.as_text():
            STATS["executable_refused"] += 1
            return
        # zlib at level 1: a render's 2.0 MB executable in 0.43 MB, read back in 10 ms
        data = zlib.compress(pickle.dumps(serialize_executable.serialize(aot)), 1)
    except Exception:  # noqa: BLE001 - e.g. a backend without serialization
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, data)
    except OSError:
        return  # a read-only cache
    STATS["executable_saved"] += 1
    program_prefetch.note_used(path)


def _load(path: Path, example: Sequence[Any], binary: Path | None) -> Callable | None:
    import jax

    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        exp = jax.export.deserialize(bytearray(data))
    except Exception:  # a file from an interrupted or foreign writer: export again
        STATS["failed"] += 1
        return None
    STATS["loaded"] += 1
    return _caller(exp, example, binary)


def _export(path: Path, fn: Callable, args: Sequence[Any],
            example: Sequence[Any], binary: Path | None) -> Callable | None:
    import jax
    import jax.tree_util as jtu

    leaves, treedef = jtu.tree_flatten(tuple(args))

    def flat(*xs):
        out = fn(*jtu.tree_unflatten(treedef, list(xs)))
        if not isinstance(out, (tuple, list)):
            raise TypeError("program_store: a stored program must return a tuple of arrays")
        return tuple(out)

    try:
        exp = _export_checked(jax.jit(flat), _avals(leaves))
        data = exp.serialize()
    except Exception:  # e.g. a program with a host callback cannot be exported
        STATS["failed"] += 1
        return None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, bytes(data))
    except OSError:
        pass  # a read-only cache: the program still runs in this process
    STATS["exported"] += 1
    return _caller(exp, example, binary)


_CUSTOM_CALL = re.compile(r"stablehlo\.custom_call @([A-Za-z0-9_.]+)")


def _export_checked(jitted, avals):
    """``jax.export.export(jitted)(*avals)``, allowing the backend's own custom calls (LAPACK
    QR in a Levenberg–Marquardt step): jax refuses them by default because their ABI may
    change between jaxlib versions, and the store's key holds the exact versions, so a stored
    program only ever runs on the jaxlib that wrote it."""
    import jax

    allowed: list[str] = []
    for _ in range(8):
        checks = [jax.export.DisabledSafetyCheck.custom_call(t) for t in allowed]
        try:
            return jax.export.export(jitted, disabled_checks=checks)(*avals)
        except ValueError as e:
            found = sorted(set(_CUSTOM_CALL.findall(str(e))) - set(allowed))
            if "custom calls" not in str(e) or not found:
                raise
            allowed += found
    raise ValueError("program_store: too many custom-call targets to allow")


def _caller(exp, example: Sequence[Any], binary: Path | None) -> Callable[..., tuple]:
    """``exp`` compiled for the example's argument types (here, so callers can time the
    compile — a persistent-cache read when warm), dispatched directly afterwards; the
    executable is stored at ``binary`` (unless ``None``)."""
    import jax.tree_util as jtu

    jitted = xla_jit(exp.call)
    hits = _cache_hits()
    try:
        aot = jitted.lower(*example).compile()
    except Exception:  # compile on first call instead
        aot = None
    else:
        if _cache_hits() == hits:
            _save_executable(binary, aot)
        else:
            # read from the persistent cache, not compiled here: XLA:CPU serialises such an
            # executable without the kernels it was loaded with, and a later process that
            # loads it fails ("NOT_FOUND: Function ..._fusion not found"; measured). Only an
            # executable this process compiled is stored.
            STATS["executable_not_compiled_here"] += 1

    def call(*args):
        leaves = jtu.tree_leaves(tuple(args))
        if aot is not None:
            try:
                return tuple(aot(*leaves))
            except TypeError:  # other argument types (e.g. weak types): the jitted form
                pass
        return tuple(jitted(*leaves))

    return call
