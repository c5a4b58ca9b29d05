"""The ``bayesmap`` command line."""

from bayesmap.cli.commands import main

__all__ = ["main"]
