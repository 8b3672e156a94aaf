"""``python -m mobo``: see :mod:`mobo.cli`."""

import sys

from .cli import main

sys.exit(main())
