"""`python -m splitcell ...`: the same CLI as the `splitcell` command (useful where the console
script is not on PATH, e.g. a `pip install --target` tree)."""

import sys

from .cli import main

sys.exit(main())
