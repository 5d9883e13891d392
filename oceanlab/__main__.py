"""``python -m oceanlab`` is the ``oceanlab`` command."""

from oceanlab.cli import main

raise SystemExit(main())
