"""Leaf module (any layer may use it): how jaxcrash asks XLA to compile, and length buckets.

Three kinds of program, three ways to compile them:

- programs that run once or a few times per command (a single fit's solve, its start, the
  conditioning of one pulse, checks): compiled *quickly* (:func:`quick_jit`), with XLA's
  backend optimisations off, its classic loop emitters instead of the fusion emitters, its
  machine code generated in one piece and no reshape-mover pass, which cuts their compilation
  several-fold while they still run in milliseconds (``benchmarks/compile.py``; the figures
  are in the README); IEEE semantics are kept (no fast math), so results differ from an
  optimised program's only within the solver's tolerances;
- programs that run over batches (``fit_batch``, sweeps): plain ``jax.jit``, optimised, since
  their run time is what the user waits for;
- programs that step thousands of times through many small kernels (the contour model's runs,
  single or vmapped): optimised, with the classic emitters (:func:`stepping_jit`), which
  compile such a loop faster and run it as fast or faster (``benchmarks/contour.py``; the
  figures are in the README); its results differ from the fusion emitters' in the last bits
  only (``tests/test_collision.py``).

How XLA's CPU runtime runs a loop is the process's choice, not a program's: by default it hands
every kernel of every step to a pool of threads, and a step of a contour run is about two
hundred kernels of a few hundred bytes each, whose hand-offs between cores cost more than the
kernels. XLA compiles a loop that moves few enough bytes into one kernel on one thread instead
(its small-while-loop hoisting; the threshold is 1 KiB by default, and only ``XLA_FLAGS`` sets
it, before JAX starts). :func:`prefer_single_kernel_loops` raises the threshold to
:data:`SMALL_LOOP_BYTES`; the ``jaxcrash`` command line calls it at start-up, the library never
does (it leaves JAX's global configuration to its caller). A loop with a scatter, a sort, a
batched or large product (a call into Eigen) or a custom fusion is never hoisted, so a contour
step keeps its contractions elementwise and its programs turn custom fusions off.

An option the installed XLA does not know is dropped when XLA first refuses it (the
compilation is retried without it), so a newer or older jaxlib never breaks a command, it only
compiles as it would by default.

:func:`bucket_length` rounds a record length up to a power of two, so that records of different
lengths share compiled programs (the extra samples are masked off by their callers).

Where JAX's persistent cache is on, a quick program with a stable name is also kept compiled
between processes (:mod:`jaxcrash.program_cache`): a later command loads it without tracing.
"""

from __future__ import annotations

import functools
import os
import re
import shlex
import sys
from collections.abc import Callable
from typing import Any

import jax

from . import program_cache

__all__ = [
    "QUICK_COMPILE",
    "STEPPING_COMPILE",
    "SMALL_LOOP_BYTES",
    "bucket_length",
    "loops_in_one_kernel",
    "prefer_single_kernel_loops",
    "quick_compile_options",
    "quick_jit",
    "single_kernel_loop_flags",
    "stepping_compile_options",
    "stepping_jit",
    "tracing_turn",
]

#: XLA options of programs that run a few times: no backend optimisation, classic emitters, the
#: machine code generated in one piece (split for parallel code generation, a program takes
#: longer in all, and the cores are busy compiling the other programs of the command anyway),
#: and no reshape-mover: on a long chain of elementwise operations (a series summed by Horner's
#: rule, differentiated per unknown) it moves a reshape one operation down per round of XLA's
#: simplification, which then runs to its limit of 25 rounds instead of about 5 (Kelvin's solve
#: compiled in half the time). Moving reshapes changes no arithmetic.
QUICK_COMPILE = {
    "xla_backend_optimization_level": 0,
    "xla_cpu_use_fusion_emitters": False,
    "xla_cpu_parallel_codegen_split_count": 1,
    "xla_disable_hlo_passes": "reshape-mover",
}
#: XLA options of programs that step many times through small kernels: optimised, but with the
#: classic emitters, which compile faster and fuse such steps into fewer kernels, and without
#: XNNPACK's custom fusions (an empty list), which would keep a loop from running as one kernel
#: (:func:`prefer_single_kernel_loops`).
STEPPING_COMPILE = {"xla_cpu_use_fusion_emitters": False, "xla_cpu_experimental_ynn_fusion_type": ""}
#: The bytes a loop may move for XLA to run it as one kernel on one thread: a contour run of up to
#: about 20 000 steps of two 50-node contours (its histories count), not a batch of them.
SMALL_LOOP_BYTES = 32 * 2**20
_SMALL_LOOP_OPTION = "xla_cpu_small_while_loop_byte_threshold"
_EXTRA_OPTIONS_FLAG = "--xla_backend_extra_options="
#: The shortest bucket (records shorter than this are padded to it).
MIN_BUCKET = 256


#: The turn quick programs are traced and lowered in, for other long work under Python's lock
#: (:func:`jaxcrash.program_cache.turn`).
tracing_turn = program_cache.turn

#: The options of :data:`QUICK_COMPILE` and :data:`STEPPING_COMPILE` this XLA has not refused
#: (narrowed on first refusal).
_accepted = dict(QUICK_COMPILE)
_accepted_stepping = dict(STEPPING_COMPILE)
_UNKNOWN_OPTION = re.compile(r"No such compile option: '(\w+)'")


def quick_compile_options() -> dict[str, Any]:
    """The options of :data:`QUICK_COMPILE` the installed XLA has not refused so far.

    Returns:
        A copy of the options.
    """
    return dict(_accepted)


def stepping_compile_options() -> dict[str, Any]:
    """The options of :data:`STEPPING_COMPILE` the installed XLA has not refused so far.

    Returns:
        A copy of the options.
    """
    return dict(_accepted_stepping)


def _with_accepted(accepted: dict[str, Any], attempt: Callable[[tuple[tuple[str, Any], ...]], Any]) -> Any:
    """``attempt(options)`` with the options of ``accepted``; an option XLA refuses is dropped
    from ``accepted`` (for every later program too) and the attempt made again without it."""
    while True:
        options = tuple(sorted(accepted.items()))
        try:
            return attempt(options)
        except jax.errors.JaxRuntimeError as error:
            refused = _UNKNOWN_OPTION.search(str(error))
            if refused is None or refused.group(1) not in accepted:
                raise
            accepted.pop(refused.group(1))


def quick_jit(fn: Callable[..., Any], *, name: str | None = None, **jit_options: Any) -> Callable[..., Any]:
    """``jax.jit(fn, **jit_options)`` compiled quickly (:data:`QUICK_COMPILE`), for programs
    that run a few times. An option the installed XLA refuses is dropped, for this and every
    later program, and the compilation retried without it (no probe costs a compilation).
    With JAX's persistent cache on, the compiled program is kept between processes
    (:mod:`jaxcrash.program_cache`).

    Args:
        fn: the function to compile.
        name: the program's stable name, which with its static arguments must say everything
            ``fn`` closes over (default: ``module.qualname`` of a module-level function; a
            closure or lambda without a name is not kept between processes).
        jit_options: further ``jax.jit`` options (``static_argnames``, …).

    Returns:
        A function that calls the jitted ``fn`` (``fn`` itself inside a caller's
        transformation, whose program it then joins: XLA options apply to whole programs only).
    """
    jitted = _jit_per_options(fn, jit_options)
    kept_name = name or program_cache.module_level_name(fn)
    static = jit_options.get("static_argnames", ())
    static_names = (static,) if isinstance(static, str) else tuple(static)

    def attempt(options: tuple[tuple[str, Any], ...], args: tuple[Any, ...], kwargs: dict[str, Any]) -> Any:
        kept = program_cache.compiled(fn, kept_name, dict(options), jit_options, args, kwargs)
        if kept is not None:
            return kept(*args, **{k: v for k, v in kwargs.items() if k not in static_names})
        return jitted(options)(*args, **kwargs)

    @functools.wraps(fn)
    def call(*args: Any, **kwargs: Any) -> Any:
        if _traced(args, kwargs):
            return fn(*args, **kwargs)  # inside a caller's jit, vmap or grad: part of its program
        return _with_accepted(_accepted, functools.partial(attempt, args=args, kwargs=kwargs))

    return call


def stepping_jit(fn: Callable[..., Any], **jit_options: Any) -> Callable[..., Any]:
    """``jax.jit(fn, **jit_options)`` compiled with :data:`STEPPING_COMPILE`, for programs that
    step many times through small kernels (an option the installed XLA refuses is dropped, as
    by :func:`quick_jit`). Inside a caller's transformation (jit, vmap, grad) it is plain
    ``jax.jit``: XLA options apply to whole programs only, the caller's.

    Args:
        fn: the function to compile.
        jit_options: further ``jax.jit`` options (``static_argnames``, …).

    Returns:
        A function that calls the jitted ``fn``.
    """
    plain = jax.jit(fn, **jit_options)
    jitted = _jit_per_options(fn, jit_options)

    @functools.wraps(fn)
    def call(*args: Any, **kwargs: Any) -> Any:
        if _traced(args, kwargs):
            return plain(*args, **kwargs)
        return _with_accepted(_accepted_stepping, lambda options: jitted(options)(*args, **kwargs))

    return call


def _traced(args: tuple[Any, ...], kwargs: dict[str, Any]) -> bool:
    """Whether the call is inside a caller's transformation (jit, vmap, grad)."""
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves((args, kwargs)))


def _jit_per_options(fn: Callable[..., Any], jit_options: dict[str, Any]) -> Callable[..., Any]:
    """``options`` → ``jax.jit(fn)`` compiled with those XLA options, made once per set."""
    return functools.cache(lambda options: jax.jit(fn, compiler_options=dict(options), **jit_options))


def single_kernel_loop_flags(flags: str) -> str:
    """``XLA_FLAGS`` with XLA's small-loop threshold set to :data:`SMALL_LOOP_BYTES` (added to an
    ``--xla_backend_extra_options`` already there); unchanged where it sets the threshold itself.

    Args:
        flags: the ``XLA_FLAGS`` value.

    Returns:
        The new value.
    """
    if _SMALL_LOOP_OPTION in flags:
        return flags
    option = f"{_SMALL_LOOP_OPTION}={SMALL_LOOP_BYTES}"
    words = shlex.split(flags)
    extra = [i for i, word in enumerate(words) if word.startswith(_EXTRA_OPTIONS_FLAG)]
    if extra:
        words[extra[-1]] = f"{words[extra[-1]]},{option}"
    else:
        words.append(_EXTRA_OPTIONS_FLAG + option)
    return shlex.join(words)


def prefer_single_kernel_loops() -> bool:
    """Lets XLA run loops that move up to :data:`SMALL_LOOP_BYTES` as one kernel on one thread
    (see the module docstring), by ``XLA_FLAGS``, which XLA reads when JAX starts its backend:
    call it before the first JAX computation. A threshold already in ``XLA_FLAGS`` is left as
    it is.

    Returns:
        Whether it takes effect: False once JAX's backend has started (its loops stay as they
        are) or where ``XLA_FLAGS`` sets the threshold already.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    chosen = single_kernel_loop_flags(flags)
    if chosen == flags or _backend_started():
        return False
    os.environ["XLA_FLAGS"] = chosen
    return True


def loops_in_one_kernel(executable: Any) -> bool:
    """Whether XLA compiled every loop of a program into a kernel of its own making (no loop
    left in the program's entry computation), as :func:`prefer_single_kernel_loops` lets it.

    Args:
        executable: a compiled program (``jax.jit(f).lower(...).compile()``).

    Returns:
        True where the entry computation holds no while loop.
    """
    text = executable.as_text()
    entry = text[text.index("\nENTRY") :]
    return " while(" not in entry[: entry.index("\n}")]


def _backend_started() -> bool:
    """Whether JAX has started its backend (and read ``XLA_FLAGS``)."""
    if "jax" not in sys.modules:
        return False
    from jax._src import xla_bridge  # no public API says so; where it is missing, assume started

    return bool(getattr(xla_bridge, "backends_are_initialized", lambda: True)())


def bucket_length(n: int) -> int:
    """The bucket of a record of ``n`` samples: the next power of two, at least
    :data:`MIN_BUCKET` (at most 2n − 1 samples, so the padding costs under 2× and on average
    about a third more work).

    Args:
        n: the number of samples.

    Returns:
        The padded length.
    """
    return max(MIN_BUCKET, 1 << max(int(n) - 1, 0).bit_length())
