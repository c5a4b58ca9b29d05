"""``python -m bayesmap.cli`` runs the command line."""

from bayesmap.cli.commands import main

if __name__ == "__main__":
    raise SystemExit(main())
