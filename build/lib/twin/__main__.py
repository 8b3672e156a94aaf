"""``python -m twin``: see :mod:`twin.cli`."""

import sys

from .cli import main

sys.exit(main())
