"""Leaf module (any layer may use it): compiled programs kept on disk between processes.

JAX's persistent compilation cache (``jax_compilation_cache_dir``; the command line turns it
on) saves XLA's compilation, but JAX still traces and lowers a function in every new process to
find its program: for a fit's solve that is seconds, against tens of milliseconds to load the
compiled program. So a quick program with a stable name (``compilation.quick_jit``) is kept
there *compiled*, under ``jaxcrash-programs/``, and a later process loads the executable
without tracing anything. Such a program is not written to JAX's own cache as well (that copy
would never be read).

A program's file is named by a digest of everything its executable depends on: its name and
static arguments, the shapes and dtypes of its arguments, the compile options, the versions of
JAX and jaxlib and their numeric settings, the device and the CPU's instruction set, and a digest
of jaxcrash's own source, so that any change to the code compiles afresh. A file that cannot be
read is compiled again and rewritten; files are written whole or not at all, and the folder is
kept under :data:`MAX_BYTES` by dropping the least recently used. Like JAX's cache it holds
executables, which run when loaded: it must be the user's own folder, not one others write to.
Programs are kept on CPUs only (the device this was built and tested on).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import itertools
import math
import os
import pickle
import platform
import secrets
import tempfile
import threading
from collections import OrderedDict, deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import jax
import jaxlib
from jax.experimental import serialize_executable

__all__ = ["FOLDER", "MAX_BYTES", "MAX_LOADED", "compiled", "module_level_name", "release", "turn"]

#: The folder, inside JAX's persistent cache, of the compiled programs jaxcrash keeps.
FOLDER = "jaxcrash-programs"
#: The most the folder holds; beyond it the least recently used programs are dropped.
MAX_BYTES = 512 * 2**20
#: The most programs held in memory by this process (each holds memory mappings of its code).
MAX_LOADED = 64

#: The programs this process loaded or compiled, by key, least recently used first.
_loaded: OrderedDict[str, Any] = OrderedDict()
_loaded_lock = threading.Lock()
#: XLA's CPU client is not asked to (de)serialize from two threads at once.
_serializing = threading.Lock()


class _Turns:
    """One program traced and lowered at a time, in the order asked (re-entrant: a program
    traced inside another's turn takes it again). That work holds Python's lock: programs traced
    in several threads at once all finish late and leave XLA, which compiles without the lock,
    idle meanwhile; one at a time, each goes on to XLA as soon as it is lowered. In the order
    asked, a fit's solve, started ahead in a background thread (``jaxcrash.fit.precompile``) and
    the longest to compile, goes before the small programs conditioning its pulse."""

    def __init__(self) -> None:
        self._changed = threading.Condition()
        self._owner: int | None = None
        self._depth = 0
        self._queue: deque[int] = deque()
        self._tickets = itertools.count()

    @contextlib.contextmanager
    def turn(self) -> Iterator[None]:
        me = threading.get_ident()
        with self._changed:
            if self._owner != me:
                ticket = next(self._tickets)
                self._queue.append(ticket)
                self._changed.wait_for(lambda: self._owner is None and self._queue[0] == ticket)
                self._queue.popleft()
                self._owner = me
            self._depth += 1
        try:
            yield
        finally:
            with self._changed:
                self._depth -= 1
                if not self._depth:
                    self._owner = None
                    self._changed.notify_all()


_turns = _Turns()


def turn() -> contextlib.AbstractContextManager[None]:
    """The turn in which programs are traced and lowered, one at a time in the order asked
    (:class:`_Turns`), for other work that holds Python's lock for long (importing a large
    module): it then waits its turn instead of slowing every program traced meanwhile.

    Returns:
        A context manager holding the turn.
    """
    return _turns.turn()


#: This thread's JAX monitoring events while it compiles a program to keep (None: none).
_compile_events = threading.local()


def compiled(
    fn: Callable[..., Any],
    name: str | None,
    options: Mapping[str, Any],
    jit_options: Mapping[str, Any],
    args: tuple[Any, ...],
    kwargs: Mapping[str, Any],
) -> Any:
    """The compiled program of ``fn`` for these arguments: held in memory, else loaded from the
    folder, else compiled here and stored.

    Args:
        fn: the function.
        name: its stable name, which with its static arguments says everything ``fn`` closes
            over (None: not kept).
        options: XLA's compile options.
        jit_options: ``jax.jit``'s options (``static_argnames``; with ``static_argnums`` the
            program is not kept).
        args: the positional arguments.
        kwargs: the keyword arguments, static ones included.

    Returns:
        A ``jax.stages.Compiled``, called with the arguments less the static ones; None where
        programs are not kept (JAX's persistent cache off, another device, no stable name).
    """
    folder = _folder()
    if folder is None or name is None or "static_argnums" in jit_options:
        return None
    static = jit_options.get("static_argnames", ())
    static_names = (static,) if isinstance(static, str) else tuple(static)
    key = _key(name, options.items(), static_names, args, kwargs)
    if key is None:
        return None
    with _loaded_lock:
        if key in _loaded:
            _loaded.move_to_end(key)
            return _loaded[key]
    program = _load(folder / key)
    if program is None:
        program, fresh = _compile_afresh(fn, key, options, jit_options, args, kwargs)
        if fresh:
            _store(folder, key, program)
    with _loaded_lock:
        _loaded[key] = program
        while len(_loaded) > MAX_LOADED:
            _loaded.popitem(last=False)
    return program


def release() -> None:
    """Drops the programs this process holds in memory (they stay on disk)."""
    with _loaded_lock:
        _loaded.clear()


def module_level_name(fn: Callable[..., Any]) -> str | None:
    """``module.qualname`` of a module-level function that closes over nothing, else None."""
    qualname = getattr(fn, "__qualname__", "<")
    if getattr(fn, "__closure__", None) or "<" in qualname or not hasattr(fn, "__module__"):
        return None
    return f"{fn.__module__}.{qualname}"


def _folder() -> Path | None:
    """The folder of kept programs, or None when JAX's persistent cache is off or the runtime
    cannot be readied for loaded programs (:func:`_lapack_initializer`)."""
    cache = _setting("jax_compilation_cache_dir")
    return Path(cache) / FOLDER if cache and _lapack_initializer() is not None else None


@functools.cache
def _lapack_initializer() -> Callable[[], None] | None:
    """What readies the CPU runtime for a loaded program that calls LAPACK (a fit's solve does):
    JAX registers its LAPACK kernels only when it first lowers a linear-algebra operation, and
    such a program loaded without them crashes the process. None on another device or a JAX
    without that hook: programs are then not kept."""
    if jax.default_backend() != "cpu":
        return None
    try:
        from jax._src.lax import linalg

        return functools.cache(linalg.initialize_lapack)
    except (ImportError, AttributeError):
        return None


def _key(
    name: str, options: Iterable[tuple[str, Any]], static_names: tuple[str, ...], args: Any, kwargs: Any
) -> str | None:
    """The file name of a program: a digest of all it depends on (None where a static argument
    has no stable text, e.g. an object printed with its address)."""
    statics = repr(sorted((k, kwargs[k]) for k in static_names if k in kwargs))
    if " at 0x" in statics or " at 0x" in name:
        return None
    dynamic = {k: v for k, v in kwargs.items() if k not in static_names}
    leaves, tree = jax.tree_util.tree_flatten((args, dynamic))
    signature = [repr(jax.typeof(leaf)) for leaf in leaves]
    settings = [_setting(setting) for setting in _NUMERIC_SETTINGS]
    text = repr((name, statics, sorted(options), str(tree), signature, settings, _environment()))
    return hashlib.sha256(text.encode()).hexdigest()


#: JAX's settings that change what a traced program computes.
_NUMERIC_SETTINGS = ("jax_enable_x64", "jax_default_matmul_precision", "jax_numpy_dtype_promotion")


def _setting(name: str) -> Any:
    """JAX's configuration value ``name`` (read per call: some are changed in a block)."""
    return getattr(jax.config, name)


@functools.cache
def _environment() -> tuple[Any, ...]:
    """What every kept program depends on besides itself and JAX's settings: jaxcrash's
    source, JAX's versions, the device and the CPU's instruction set."""
    package = Path(__file__).parent
    source = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        source.update(path.relative_to(package).as_posix().encode())
        source.update(path.read_bytes())
    device = jax.devices()[0]
    return (
        source.hexdigest(),
        jax.__version__,
        jaxlib.__version__,
        device.platform,
        device.device_kind,
        device.client.platform_version,
        platform.machine(),
        _cpu_flags(),
    )


def _cpu_flags() -> str:
    """A digest of the CPU's instruction-set flags (Linux), else the processor's name: code
    compiled for one CPU may not run on another."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return hashlib.sha256(line.encode()).hexdigest()
    return platform.processor()


def _compile_afresh(
    fn: Callable[..., Any],
    key: str,
    options: Mapping[str, Any],
    jit_options: Mapping[str, Any],
    args: tuple[Any, ...],
    kwargs: Mapping[str, Any],
) -> tuple[Any, bool]:
    """``fn`` compiled for these arguments, and whether XLA compiled it here (not JAX's cache).

    An executable JAX loaded from its own cache does not serialize whole (loaded again, its
    kernels are missing), so the program is compiled under a name of its own (its function's
    name and key), which JAX's cache holds only if this program was compiled before and its
    file since lost or damaged; then it is compiled once more under a name never used before.
    JAX's monitoring events of this thread say where the executable came from; a JAX that
    records other events never has programs kept (nothing breaks, nothing is saved)."""
    base = getattr(fn, "__name__", None) or getattr(getattr(fn, "func", None), "__name__", "program")
    for suffix in ("", f"_{secrets.token_hex(6)}"):

        def program(*call_args: Any, **call_kwargs: Any) -> Any:
            return fn(*call_args, **call_kwargs)

        program.__name__ = program.__qualname__ = f"{base}__kept_{key[:12]}{suffix}"
        executable, events = _compile_listening(program, options, jit_options, args, kwargs)
        if "/jax/compilation_cache/cache_hits" not in events:
            return executable, "/jax/compilation_cache/compile_requests_use_cache" in events
    return executable, False


def _compile_listening(
    program: Callable[..., Any],
    options: Mapping[str, Any],
    jit_options: Mapping[str, Any],
    args: tuple[Any, ...],
    kwargs: Mapping[str, Any],
) -> tuple[Any, list[str]]:
    """``program`` compiled, with the JAX monitoring events this thread recorded meanwhile."""
    _listen_to_compilations()
    _compile_events.names = []
    try:
        jitted = jax.jit(program, compiler_options=dict(options), **jit_options)
        with _turns.turn():
            lowered = jitted.lower(*args, **kwargs)
        with _not_in_jax_cache():
            return lowered.compile(), _compile_events.names
    finally:
        _compile_events.names = None


def _not_in_jax_cache() -> contextlib.AbstractContextManager[Any]:
    """A block in which this thread's compilations are not written to JAX's persistent cache:
    a kept program is kept here, and JAX's copy of it (serialized and written again, about
    0.1 s for a solve) would never be read (:func:`_compile_afresh`). A JAX without this
    setting writes it as before."""
    try:
        from jax._src import config

        return config.persistent_cache_min_compile_time_secs(math.inf)
    except (ImportError, AttributeError, TypeError):
        return contextlib.nullcontext()


@functools.cache
def _listen_to_compilations() -> None:
    def record(event: str, **_: Any) -> None:
        names = getattr(_compile_events, "names", None)
        if names is not None:
            names.append(event)

    jax.monitoring.register_event_listener(record)


def _load(path: Path) -> Any:
    """The program kept at ``path``, or None (absent or unreadable: it is compiled anew)."""
    try:
        content = path.read_bytes()
    except OSError:  # absent: compiled anew
        return None
    try:
        kept = pickle.loads(content)
        if kept["lapack"]:  # readied only where needed: it imports SciPy's LAPACK (0.4 s)
            initialize = _lapack_initializer()
            assert initialize is not None  # programs are kept only where it exists
            initialize()
        with _serializing:
            program = serialize_executable.deserialize_and_load(*kept["program"])
    except Exception:  # damaged or foreign: dropped, compiled anew and rewritten
        with contextlib.suppress(OSError):
            path.unlink()
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # recently used: kept when the folder is trimmed
    return program


def _store(folder: Path, key: str, program: Any) -> None:
    """Keeps ``program`` in ``folder`` as ``key``, whole or not at all (written beside it, then
    renamed), then trims the folder to :data:`MAX_BYTES`. A program that cannot be serialized
    (host callbacks) or a folder that cannot be written leaves the folder as it was."""
    unloaded = getattr(program._executable, "_unloaded_executable", None)
    if unloaded is None or getattr(unloaded, "host_callbacks", None):
        return
    with contextlib.suppress(Exception):
        with _serializing:
            serialized = serialize_executable.serialize(program)
        content = pickle.dumps({"lapack": "lapack" in program.as_text(), "program": serialized})
        folder.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=folder, prefix=".writing-")
        try:
            with os.fdopen(handle, "wb") as file:
                file.write(content)
            os.replace(temporary, folder / key)
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temporary)
        _trim(folder)


def _trim(folder: Path) -> None:
    """Drops the least recently used programs until the folder holds at most :data:`MAX_BYTES`."""
    files = []
    for path in folder.iterdir():
        with contextlib.suppress(OSError):
            if not path.name.startswith("."):
                status = path.stat()
                files.append((status.st_mtime, status.st_size, path))
    total = sum(size for _, size, _ in files)
    for _, size, path in sorted(files):
        if total <= MAX_BYTES:
            break
        with contextlib.suppress(OSError):
            path.unlink()
            total -= size
