"""``python -m deploy``: see :mod:`deploy.cli`."""

import sys

from .cli import main

sys.exit(main())
