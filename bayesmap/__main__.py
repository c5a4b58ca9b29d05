"""``python -m bayesmap`` runs the command line."""

from bayesmap.cli.commands import main

# a dask or process-pool worker re-imports this module: it must not run the CLI
if __name__ == "__main__":
    raise SystemExit(main())
