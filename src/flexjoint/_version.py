"""The package version, read from the installed metadata (defined once, in pyproject.toml)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("flexjoint")
except PackageNotFoundError:  # a source tree on sys.path without an install
    __version__ = "0+unknown"
