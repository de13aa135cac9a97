"""``python -m pglab ...``: the ``pglab`` command (pglab.cli) without the installed script."""

from pglab.cli import main

raise SystemExit(main())
