"""The console script ``vlyap``: the Typer app with every command registered, one-line errors, exit codes."""

from __future__ import annotations

import sys

import typer

from . import commands  # noqa: F401  (registers every command on the app)
from .app import app
from .common import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, failures, known_errors, log


def _is_usage_error(exc: BaseException) -> bool:
    """Typer's (vendored) click UsageError and its subclasses, without importing private modules."""
    return any(c.__name__ == "UsageError" for c in type(exc).__mro__) and hasattr(exc, "format_message")


def main(argv: list[str] | None = None) -> int:
    """Entry point: one-line errors with exit code 2 (bad input) or 1 (a cluster that failed under the
    job), Ctrl-C exits 130, no tracebacks for users."""
    try:
        rv = app(args=argv, standalone_mode=False, prog_name="vlyap")
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except (typer.Abort, KeyboardInterrupt):
        log("vlyap: interrupted; no result written")
        return EXIT_INTERRUPTED
    except known_errors() as exc:
        log(f"vlyap: error: {exc}")
        return EXIT_USAGE
    except failures() as exc:
        log(f"vlyap: error: {exc}")
        return EXIT_FAILED
    except Exception as exc:
        if _is_usage_error(exc):
            msg = " ".join(exc.format_message().split())
            log(f"vlyap: error: {msg}")
            return EXIT_USAGE
        raise
    return int(rv) if isinstance(rv, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
