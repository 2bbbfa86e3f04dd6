"""The documentation's examples as tests (Sybil): every ``python`` and ``sh`` block of
``README.md`` and ``docs/*.md`` runs, so the docs cannot drift from the code.

* A page's ``python`` blocks run in order in one namespace; its ``sh`` blocks run in bash,
  with the virtual environment's ``bin/`` first on ``PATH`` (``jaxshade`` is the installed
  command). Both run in a fresh folder per page in which ``data/`` is the repository's, so a
  page reads the bundled scenes as a user in a clone does and writes nowhere in the tree.
* ``<!-- slow -->`` on the line before a block marks it ``slow`` (left out of the quick tier;
  the README's test command runs it); ``<!-- skip: next "why" -->`` (Sybil's own) shows a
  block that is not run, with the reason: setting up a machine, running the suite itself.
* Blocks in other languages (``text``, ``json``, ``console``) are shown, not run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from sybil import Sybil
from sybil.parsers.markdown import CodeBlockParser, PythonCodeBlockParser, SkipParser

ROOT = Path(__file__).resolve().parent
SLOW_MARK = "<!-- slow -->"
SHELL_TIMEOUT_S = 600

# the suite never writes into the user's compilation cache (tests/conftest.py does the same)
os.environ.setdefault("JAXSHADE_CACHE_DIR", "off")


def _enter_page(namespace: dict) -> None:
    """A fresh working folder for one page, with the repository's ``data/`` in it."""
    folder = Path(tempfile.mkdtemp(prefix="jaxshade-docs-"))
    (folder / "data").symlink_to(ROOT / "data", target_is_directory=True)
    namespace["_docs_cwd"] = os.getcwd()
    namespace["_docs_folder"] = folder
    os.chdir(folder)


def _leave_page(namespace: dict) -> None:
    os.chdir(namespace["_docs_cwd"])


def _run_shell(example) -> None:
    """Run an ``sh`` block with ``bash -euo pipefail``; a non-zero exit fails the example with
    the block's output."""
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    p = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", example.parsed], capture_output=True, text=True,
        cwd=example.namespace["_docs_folder"], env=env, timeout=SHELL_TIMEOUT_S,
    )  # fmt: skip
    if p.returncode != 0:
        raise AssertionError(
            f"exit {p.returncode}\n--- stdout\n{p.stdout[-4000:]}\n--- stderr\n{p.stderr[-4000:]}"
        )


pytest_collect_file = Sybil(
    parsers=[PythonCodeBlockParser(), CodeBlockParser("sh", _run_shell), SkipParser()],
    patterns=["README.md", "docs/*.md"],
    setup=_enter_page,
    teardown=_leave_page,
).pytest()


def pytest_collection_modifyitems(config, items):
    """``slow`` for the blocks that ``<!-- slow -->`` precedes."""
    for item in items:
        example = getattr(item, "example", None)
        if example is None:
            continue
        before = example.document.text[: example.region.start].rstrip()
        if before.endswith(SLOW_MARK):
            item.add_marker(pytest.mark.slow)
