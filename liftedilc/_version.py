"""The package version (one place; imported by the package, reports and the CLI)."""

__version__ = "0.3.0.dev0"
