"""Verbs of the ``jaxshade`` command line, one module each.

Each module ``jaxshade/cli/<verb>.py`` exposes

* ``add_parser(subparsers) -> None``: adds its sub-parser (``subparsers.add_parser(...)``) and
  sets ``func=run`` on it via ``set_defaults``;
* ``run(args) -> int``: does the work and returns the exit status (0 on success).

Register a new verb by adding its module name to ``jaxshade.cli.COMMANDS``. Bad user input
(a bad option value, an unreadable file) should raise :class:`InputError` or
:class:`jaxshade.scene.SceneError`; the CLI turns both into exit status 2 with a one-line
message. Any other exception is an internal error (exit status 1).

Imports: ``jaxshade --help`` imports every verb module, and ``check``, ``shadows``, ``areas``
and ``render --path reference`` must not import JAX (``docs/cli.md``). So a verb
module imports only JAX-free modules at its top; a verb that needs JAX imports the JAX
modules inside ``run``, after :func:`use_jax` (float64 and the compilation cache must be set
before JAX creates its first array or compiles its first program).
"""

from __future__ import annotations

import json
import math
import os
import sys
from typing import Any

from ..compilation.cache import enable_compilation_cache
from ..errors import InputError as InputError  # re-exported

# one line per verb for `jaxshade --help`: the CLI lists the verbs from here without
# importing their modules (only the verb being run is imported)
HELP: dict[str, str] = {
    "check": "validate a scene file and print a summary",
    "shadows": "compute exact shadows and write the shadowed scene",
    "areas": "polygon areas and lit areas per light (--gradient: their derivatives)",
    "render": "render the scene's camera view (PNG or .npy), optionally the hidden-line SVG",
    "demo": "run the whole pipeline on the embedded demo scene (no files needed)",
    "fit_light": "recover lights (position or direction, intensity, ambient) from a target "
    "image, searching globally when the local fit does not converge",
    "fit_bump": "fit a material's bump table to target images",
    "fit_object": "recover an object's rigid motion (translation, rotation, scale) from a "
    "target image",
    "sun_study": "sunlit fraction of every polygon at every daylight step (Dask)",
    "import_idf": "an EnergyPlus model (.idf or .epJSON) as a scene, one object per surface",
}


def verb_parser(subparsers: Any, module: str, description: str) -> Any:
    """The sub-parser of the verb defined in ``module`` (pass ``__name__``): named after the
    module (``fit_light`` → ``fit-light``), with its line from :data:`HELP`."""
    name = module.rpartition(".")[2]
    return subparsers.add_parser(name.replace("_", "-"), help=HELP[name], description=description)


def parse_vector(text: str, option: str) -> tuple[float, float, float]:
    """``"x,y,z"`` → three finite floats; ``InputError`` naming ``option`` otherwise."""
    try:
        values = tuple(float(t) for t in text.split(","))
    except ValueError:
        raise InputError(f"{option} {text!r}: expected three numbers x,y,z") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(f"{option} {text!r}: expected three finite numbers x,y,z")
    return values  # type: ignore[return-value]


def emit_json(obj: dict[str, Any]) -> None:
    """Print exactly one JSON object on stdout (the ``--json`` contract)."""
    sys.stdout.write(json.dumps(obj, allow_nan=False) + "\n")
    sys.stdout.flush()


def report(args: Any, doc: dict[str, Any], summary: str) -> int:
    """The end of a verb that writes ``args.output``: ``doc`` as JSON with ``--json``, else the
    human ``summary`` line, on stderr when the data itself went to stdout (``args.output`` is
    None) so that stdout stays the data alone. Returns 0, the verb's exit code."""
    if args.json:
        emit_json(doc)
    else:
        print(f"{args.output if args.output is not None else 'stdout'}: {summary}",
              file=sys.stderr if args.output is None else sys.stdout)  # fmt: skip
    return 0


def add_json_flag(parser: Any) -> None:
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object on stdout and nothing else"
    )


def use_jax(args: Any = None) -> None:
    """Set JAX up for a verb that computes with it: float64, and the persistent compilation
    cache (:func:`jaxshade.compilation.cache.enable_compilation_cache`; ``JAXSHADE_CACHE_DIR``);
    a bad ``JAXSHADE_XLA`` (:mod:`jaxshade.compilation.options`) is an input error, before any work.

    With the verb's parsed ``args``, the stored executables that the same command line used
    last time are read ahead in a thread (:func:`jaxshade.compilation.store.prefetch`) while the
    verb goes on: call it after any process pool of the clipper has run (a fork after JAX has
    started its threads is unsafe), as early as that allows."""
    import jax

    from ..compilation.options import setting

    try:
        setting()
    except ValueError as e:
        raise InputError(str(e)) from None
    jax.config.update("jax_enable_x64", True)
    if enable_compilation_cache() is not None and args is not None:
        from ..compilation import store as program_store

        program_store.prefetch(command_tag(args))


def command_tag(args: Any) -> str:
    """A command line as the read-ahead's hint knows it: the verb's parsed arguments (not the
    function it runs) and the working folder (relative paths name other files elsewhere)."""
    items = sorted((k, repr(v)) for k, v in vars(args).items() if k != "func")
    return json.dumps([os.getcwd(), items])


def read_targets(scene: Any, paths: list[str]) -> list[Any]:
    """The target images at ``paths``, each checked against the scene camera's size:
    float64 arrays (H, W, 3) (:func:`jaxshade.fitting.targets.read_target`)."""
    from ..fitting.targets import read_target

    size = (scene.camera.width, scene.camera.height)
    return [read_target(p, size) for p in paths]


def run_fit(verb: str, label: str, model: Any, params0: Any, target: Any, **options: Any) -> Any:
    """:func:`jaxshade.fit` for a verb: with a progress line on stderr (when a terminal), not
    raising when the fit does not converge (``throw=False``) but warning on stderr in one
    line. Returns the :class:`jaxshade.FitResult`."""
    from ..fitting import fit
    from ..io.progress import Progress

    with Progress(f"{verb} {label}") as progress:
        result = fit(model, params0, target, throw=False, callback=progress, **options)
    if not result.succeeded:
        if not result.topology_stable:
            why = "topology did not settle"
        else:
            from optimistix import RESULTS

            why = RESULTS[result.result]
        print(f"jaxshade {verb}: warning: the fit did not converge ({why})", file=sys.stderr)
    return result


def finite_or_none(x: float) -> float | None:
    """``float(x)``, or ``None`` for a NaN or infinity (JSON has no such numbers)."""
    return float(x) if math.isfinite(x) else None
