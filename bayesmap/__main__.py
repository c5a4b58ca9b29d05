"""``python -m bayesmap`` runs the command line."""

from bayesmap.cli import main

raise SystemExit(main())
