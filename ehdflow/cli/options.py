"""Options shared by several commands: ``--set``, ``--vary``, ``--workers``, ``--scheduler``, ``--quiet``,
``--figure-format``, and the lists of numbers (``--voltages-kV``, ``--gaps-mm``) in one grammar.

``--quiet`` has one meaning on every command: no progress lines and no informational output; warnings and
errors are still printed (to stderr), and every file is written as without it.
"""

from __future__ import annotations

import argparse


def workers_count(text: str) -> int:
    """argparse type of ``--workers``: an integer >= 0."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--workers {text!r}: expected an integer >= 0") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"--workers {n}: expected an integer >= 0")
    return n


def parse_values(option: str, words, unit: str = "", positive: bool = True) -> tuple[float, ...]:
    """The numbers of a list option (``--voltages-kV 1 2``, ``1,2``, ``1:11:1``, mixed: ``1:5:1,8 10``), in
    the option's unit; a CaseError naming the option, the value and the allowed form otherwise.

    Every list option of the command line goes through this one parser (``ehdflow.config.ranges.value_list``,
    the grammar the library's ``breakdown.study.parse_voltages`` uses too); declare it with
    ``add_values_option``.
    """
    from ehdflow.config.ranges import VALUES_FORM, value_list

    words = [words] if isinstance(words, str) else list(words)
    for word in words:   # nargs="+" also takes the positional arguments that follow the option
        if word.endswith((".toml", ".csv", ".json")) or "/" in word:
            from ehdflow.errors import CaseError

            raise CaseError(option, word, f"numbers in {unit}: {VALUES_FORM}",
                            f"put the files before {option}, or end its list with --")
    return value_list(option, words, unit, positive)


def add_values_option(p: argparse.ArgumentParser, option: str, unit: str, what: str, **kwargs) -> None:
    """A list option in the one grammar of ``parse_values`` (``nargs="+"``; parse the words after argparse)."""
    from ehdflow.config.ranges import VALUES_FORM

    p.add_argument(option, nargs="+", metavar="V", help=f"{what} [{unit}]: {VALUES_FORM}", **kwargs)


def add_set_option(p: argparse.ArgumentParser, what: str = "override a case key") -> None:
    """``--set SECTION.KEY=VALUE`` (TOML value syntax), repeatable."""
    p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help=f"{what} (TOML value syntax), repeatable")


QUIET_HELP = "no progress and no informational output (warnings and errors are still printed)"


def add_quiet_option(p: argparse.ArgumentParser) -> None:
    """``--quiet`` (see the module docstring); ``--no-progress`` is kept as a hidden alias."""
    p.add_argument("--quiet", "--no-progress", dest="quiet", action="store_true", help=QUIET_HELP)


def add_figure_option(p: argparse.ArgumentParser) -> None:
    """``--figure-format png|svg|pdf``: every figure as a 200 dpi PNG, and also as SVG or PDF beside it."""
    p.add_argument("--figure-format", choices=("png", "svg", "pdf"), default=None,
                   help="also write every figure as SVG or PDF beside its 200 dpi PNG")


def add_vary_option(p: argparse.ArgumentParser) -> None:
    """``--vary SECTION.KEY=V1,V2,...|FIRST:LAST:STEP``, repeatable: the Cartesian product of the values."""
    p.add_argument("--vary", action="append", default=[], metavar="SECTION.KEY=VALUES",
                   help="parametric sweep: V1,V2,... or FIRST:LAST:STEP (LAST included); repeat for the "
                        "Cartesian product, e.g. --vary geometry.gap_mm=0.3,0.6,0.9")


def apply_figure_format(args) -> None:
    """Set the figure format chosen on the command line (inherited by worker processes)."""
    fmt = getattr(args, "figure_format", None)
    if fmt:
        from ehdflow.io.figures import set_figure_format

        set_figure_format(fmt)


def say(args):
    """``print`` unless ``--quiet``: the informational output of a command."""
    return (lambda *a, **k: None) if getattr(args, "quiet", False) else print


def progress_for(args, label: str):
    """A ``progress(done, total, text)`` callback on stderr, or None with ``--quiet``."""
    from ehdflow.io.progress import step_progress

    return step_progress(label, not getattr(args, "quiet", False))


def add_execution_options(p: argparse.ArgumentParser) -> None:
    """How a sweep runs: ``--workers N``, ``--scheduler ADDRESS``, ``--quiet`` and ``--figure-format``."""
    p.add_argument("--workers", type=workers_count, default=None, metavar="N",
                   help="local worker processes (default: the CPUs available; 0: run in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://host:8786 (needs dask[distributed])")
    add_quiet_option(p)
    add_figure_option(p)


def poly_text(a: float, b: float, x: str = "V") -> str:
    """``a x^2 + b x`` with the sign of ``b`` written once: ``7.46 V^2 - 7.356e-06 V``."""
    return f"{a:.4g} {x}^2 {'-' if b < 0 else '+'} {abs(b):.4g} {x}"


def values_text(values, unit: str = "") -> str:
    """``7, 10 kV``: a list of numbers for a message (not a Python list)."""
    return ", ".join(f"{float(v):g}" for v in values) + (f" {unit}" if unit else "")
