"""``python -m baselines``: :func:`baselines.cli.main`."""

from .cli import main

raise SystemExit(main())
