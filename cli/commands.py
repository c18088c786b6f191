"""Imports every command module so that each registers its commands on the Typer app.

One line per module; keep the list sorted. `run` lives in app.py.
"""

from . import sweep  # noqa: F401
