"""The one mapping from errors to exit codes, for every command.

A user error (a bad case key or value, an unknown name, a missing or
unreadable file, an output path that cannot be written) prints one line
``ehdflow: error: …`` naming the key, the value and the allowed range and
exits with 2; a solver that does not converge exits with 3; Ctrl-C with 130.
No tracebacks.

A command with ``--out DIR`` holds an exclusive lock on DIR while it runs (a
second run into it fails at once, exit 2) and leaves DIR's manifest of the
files it wrote (``ehdflow.io.outputs.output_run``).
"""

from __future__ import annotations

import functools
import sys

from ehdflow.errors import ConvergenceError, EhdflowError, show_warning

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_CONVERGENCE, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def _error(text: str) -> None:
    print(f"ehdflow: error: {text}", file=sys.stderr)


def plain_warnings() -> None:
    """Show every Python warning of this process as ``show_warning`` does."""
    import warnings

    warnings.showwarning = show_warning


def exit_code(func):
    """Wrap a command ``func(args) -> int`` so that every error becomes one line and its exit code."""

    @functools.wraps(func)
    def command(args) -> int:
        from ehdflow.io.outputs import output_run

        try:
            with output_run(getattr(args, "out", None), "ehdflow " + " ".join(sys.argv[1:2])):
                return int(func(args) or EXIT_OK)
        except ConvergenceError as exc:
            _error(str(exc))
            return EXIT_CONVERGENCE
        except EhdflowError as exc:
            _error(str(exc))
            return EXIT_INPUT
        except BrokenPipeError:
            return EXIT_OK
        except OSError as exc:  # e.g. --out names an existing file, a read-only or full disk
            where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
            _error(f"{exc.strerror or exc}{where}: choose another output path or check permissions")
            return EXIT_INPUT
        except KeyboardInterrupt:
            print("ehdflow: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED

    return command
