"""Writes the small EnergyPlus models of ``tests/idf/`` (their generator is
:mod:`jaxshade.testing.energyplus_models`; the tests also make scaled copies from it).

    .venv/bin/python tests/idf/make_idfs.py [--scale S] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from jaxshade.testing.energyplus_models import MODELS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0, help="every length times this")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    for name, make in MODELS.items():
        (a.out / name).write_text(make(a.scale))


if __name__ == "__main__":
    main()
