"""``python -m rl``: see :mod:`rl.cli`."""

import sys

from .cli import main

sys.exit(main())
