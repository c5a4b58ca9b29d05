"""The package version (one place; read by the package, the CLI and reports)."""

__version__ = "0.2.0"
