"""Imports every command module so that each registers its commands on the Typer app.

One line per module (so parallel branches merge cleanly); keep the list sorted. `run` lives in app.py.
"""

# isort: skip_file

from . import converge  # noqa: F401
from . import figures  # noqa: F401
from . import params_cmd  # noqa: F401
from . import phase  # noqa: F401
from . import plot  # noqa: F401
from . import show  # noqa: F401
from . import sweep  # noqa: F401
