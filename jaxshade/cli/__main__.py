"""``python -m jaxshade.cli``: the ``jaxshade`` command line."""

import sys

from . import console_main

sys.exit(console_main())
