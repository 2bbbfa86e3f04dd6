"""The ``jaxshade`` command line (``docs/cli.md``).

Verbs live in ``jaxshade/cli/<verb>.py`` (see :mod:`jaxshade.cli.common` for the protocol);
adding one is adding its module name to :data:`COMMANDS` (and its one-line help to
:data:`jaxshade.cli.common.HELP`). Every listed module must import: a missing verb is a bug, not
something to hide. Only the module of the verb being run is imported; the others are listed
from their help line, so ``jaxshade --help`` imports no verb (and no numpy, shapely or JAX).

Exit status: 0 success; 2 bad input (invalid scene, unreadable file, bad option) with one line
on stderr naming the file and the problem; 1 internal error, one line plus a hint to rerun with
``JAXSHADE_DEBUG=1``, which prints the traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import importlib
import os
import sys
import traceback
from collections.abc import Sequence

from .. import __version__
from ..errors import InputError, SceneError
from .common import HELP

# module names under jaxshade.cli.common, in the order `jaxshade --help` lists them
COMMANDS: tuple[str, ...] = (
    "check", "shadows", "areas", "render", "demo", "fit_light", "fit_bump", "fit_object",
    "sun_study", "import_idf",
)


def _chosen(argv: Sequence[str]) -> str | None:
    """The verb named on the command line: the first argument that is not an option (the
    top-level options, ``--help`` and ``--version``, take no values)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; the verb named in ``argv`` (if any) gets its full sub-parser, the others a
    placeholder with their help line (``argv=None``: every verb in full)."""
    parser = argparse.ArgumentParser(
        prog="jaxshade",
        description="Differentiable object-space polygon shadows (Atherton-Weiler-Greenberg "
        "1978) and bump mapping (Blinn 1978) in JAX.",
        epilog="Exit status: 0 success, 2 bad input, 1 internal error "
        "(set JAXSHADE_DEBUG=1 for tracebacks).",
    )
    parser.add_argument("--version", action="version", version=f"jaxshade {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = None if argv is None else _chosen(argv)
    for name in COMMANDS:
        verb = name.replace("_", "-")
        if argv is None or verb == chosen or name not in HELP:
            importlib.import_module(f".{name}", __package__).add_parser(sub)
        else:
            sub.add_parser(verb, help=HELP[name])
    return parser


# options whose value is a comma list of numbers: "--init -1,2,3" is a value, not an option
VECTOR_OPTIONS = ("--init", "--bounds")


def _vector_values(argv: list[str]) -> list[str]:
    """``argv`` with ``--init -1,2,3`` written ``--init=-1,2,3`` (argparse would read a value
    that starts with a minus and is not a plain number as an option)."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in VECTOR_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-") and (
                argv[i + 1][1:2].isdigit() or argv[i + 1][1:2] == "."):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def _debug() -> bool:
    return os.environ.get("JAXSHADE_DEBUG", "") not in ("", "0")


def _say(prefix: str, message: str) -> None:
    print(f"{prefix}: {' '.join(str(message).split())}", file=sys.stderr)


# Python's default first-generation threshold (700 allocations) makes a JAX verb collect
# hundreds of times while it imports and traces (building JAX's trace objects allocates
# millions), each full collection walking every imported object: 0.75 s of a cold
# `fit-light` (5 full collections, 0.56 s of it; measured with gc.callbacks). 10,000 leaves
# 0.2 s and no full collection, at the same peak memory (480 MB vs 494 MB).
_GC_THRESHOLD = (10_000, 10, 10)


@contextlib.contextmanager
def _fewer_collections():
    """The command's own garbage-collector thresholds, restored after it (``main`` also runs
    in-process: in tests, in scripts)."""
    before = gc.get_threshold()
    gc.set_threshold(*_GC_THRESHOLD)
    try:
        yield
    finally:
        gc.set_threshold(*before)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (the console script exits with it)."""
    with _fewer_collections():
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    prog = "jaxshade"
    try:
        argv = _vector_values(sys.argv[1:] if argv is None else list(argv))
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        if getattr(args, "func", None) is None:
            parser.print_usage(sys.stderr)
            _say(prog, "error: a COMMAND is required (see jaxshade --help)")
            return 2
        prog = f"jaxshade {args.command}"
        return int(args.func(args) or 0)
    except SystemExit as e:  # argparse: --help / --version exit 0, usage errors exit 2
        if e.code is None or isinstance(e.code, int):
            return int(e.code or 0)
        _say(prog, str(e.code))
        return 2
    except (SceneError, InputError) as e:
        if _debug():
            traceback.print_exc()
        _say(prog, f"error: {e}")
        return 2
    except OSError as e:  # a file we were asked to read or write
        if _debug():
            traceback.print_exc()
        where = f"{e.filename}: " if e.filename else ""
        _say(prog, f"error: {where}{e.strerror or e}")
        return 2
    except KeyboardInterrupt:
        _say(prog, "interrupted")
        return 130
    except Exception as e:  # noqa: BLE001 -- the last line of defence: report, never crash
        if _debug():
            traceback.print_exc()
        _say(
            prog,
            f"internal error: {type(e).__name__}: {e} "
            "(rerun with JAXSHADE_DEBUG=1 for the traceback)",
        )
        return 1


def console_main() -> int:
    """The ``jaxshade`` console script (and ``python -m jaxshade.cli``): :func:`main`, then the
    interpreter's exit is spared its garbage collections over the heap the verb leaves (JAX's
    caches of traced programs: millions of objects). ``gc.freeze`` moves every object to the
    permanent generation, which the collections at exit skip; they took 0.7-0.8 s of a cold
    `fit-light` (teardown 0.88 s, 0.19 s after the freeze). Objects are still freed by
    reference count, and files are closed by the verbs that open them; what the freeze skips
    is only garbage in reference cycles, which the operating system takes back with the
    process. Not in ``main``, which also runs in-process (tests, scripts) and returns."""
    code = main()
    gc.freeze()
    return code
