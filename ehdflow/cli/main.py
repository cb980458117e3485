"""Command line: ``ehdflow run | pump-curve | calibrate | sweep | breakdown | ring | reproduce | models |
case-reference``.

Every command is wrapped by ``ehdflow.cli.errors.exit_code``: a user error prints one line naming the key,
the value and the allowed range (exit 2), a solver that does not converge exits with 3. No tracebacks.
"""

from __future__ import annotations

import argparse

from ehdflow._version import __version__
from ehdflow.cli.breakdown import add_breakdown_parser
from ehdflow.cli.errors import exit_code, plain_warnings
from ehdflow.cli.options import (
    add_figure_option,
    add_quiet_option,
    add_set_option,
    apply_figure_format,
    say,
    workers_count,
)
from ehdflow.cli.pump import add_pump_parsers
from ehdflow.cli.ring import add_ring_parser
from ehdflow.cli.sweep import add_sweep_parser
from ehdflow.threads import limit_threads

EPILOG = """examples:
  ehdflow reproduce --out out/paper --quick
  ehdflow pump-curve cases/paper_pump_curve.toml --out out/pump
  ehdflow run cases/paper_pump_ohmic.toml --out out/ohmic
  ehdflow run cases/paper_pump_ohmic.toml --out out/gap06 --set geometry.gap_mm=0.6 --set electric.voltage_kV=8
  ehdflow models
  ehdflow case-reference > docs/case_reference.md
"""


def _cmd_run(args) -> int:
    from ehdflow.config.case import load_case
    from ehdflow.jobs.run import run_case

    case = load_case(args.case, args.set or [])
    run_case(case, args.out, log=say(args), allow_breakdown=args.allow_breakdown, warn=_warn)
    return 0


def _warn(message: str) -> None:
    import sys

    print(f"WARNING: {message}", file=sys.stderr)


def _cmd_models(args) -> int:
    from ehdflow.electric.registry import MODELS, model_names

    for name in model_names():
        doc = (MODELS[name].__doc__ or "").strip().splitlines()
        print(f"{name:22s} {doc[0] if doc else ''}")
    return 0


def _cmd_reference(args) -> int:
    from ehdflow.config.case import case_reference_markdown

    print(case_reference_markdown())
    return 0


#: the defaults of ``reproduce --identify-samples``, full and --quick (= ehdflow.jobs.reproduce.IDENTIFY_SAMPLES and
#: QUICK_IDENTIFY_SAMPLES, kept here so the parser does not import the job; tests/test_reproduce_claims.py checks)
REPRODUCE_IDENTIFY_SAMPLES = (16, 2)


def _identify_samples(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if not 0 <= n <= 100000:
        raise argparse.ArgumentTypeError(f"{text!r}: an integer in [0, 100000]")
    return n


def _cmd_reproduce(args) -> int:
    from ehdflow.jobs.reproduce import reproduce

    s = reproduce(args.out, quick=args.quick, workers=args.workers, log=say(args), progress=not args.quiet,
                  identify_samples=args.identify_samples)
    check = (s.get("quick") or {}).get("coupled_check")
    return 1 if check is not None and not check["passed"] else 0   # a failed smoke test is a failed command


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ehdflow", description="Finite-volume EHD pump solver.",
                                epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"ehdflow {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    r = sub.add_parser("run", help="solve one case and write summary.json, fields.vtu, fields.png",
                       epilog="example:\n  ehdflow run cases/paper_pump_ohmic.toml --out out/ohmic "
                              "--set electric.voltage_kV=8",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("case", help="case TOML file")
    r.add_argument("--out", required=True, help="output directory")
    add_set_option(r)
    add_quiet_option(r)
    add_figure_option(r)
    r.add_argument("--allow-breakdown", action="store_true",
                   help="solve even where the breakdown law predicts failure (the summary marks it)")
    r.set_defaults(func=_cmd_run)
    q = sub.add_parser("reproduce", help="redo the paper end to end: report.md/html with paper vs ehdflow",
                       epilog="examples:\n  ehdflow reproduce --out out/paper --quick\n"
                              "  ehdflow reproduce --out out/paper",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    q.add_argument("--out", required=True, help="output directory")
    q.add_argument("--quick", action="store_true",
                   help="a smoke test of the whole chain (under 3 min on two cores; docs/reproduce.md), not results")
    q.add_argument("--workers", type=workers_count, default=None,
                   help="local worker processes for the pump curves and the claims search")
    q.add_argument("--identify-samples", type=_identify_samples, default=None, metavar="N",
                   help="samples of the robot-claims feasibility search (ring identify) inside reproduce; 0 skips "
                        f"the search (default: {REPRODUCE_IDENTIFY_SAMPLES[0]}, with --quick "
                        f"{REPRODUCE_IDENTIFY_SAMPLES[1]})")
    add_quiet_option(q)
    add_figure_option(q)
    q.set_defaults(func=_cmd_reproduce)
    m = sub.add_parser("models", help="list the charge models ([electric] model = ...)",
                       epilog="example:\n  ehdflow models", formatter_class=argparse.RawDescriptionHelpFormatter)
    m.set_defaults(func=_cmd_models)
    c = sub.add_parser("case-reference", help="print the case-file reference (Markdown)",
                       epilog="example:\n  ehdflow case-reference > docs/case_reference.md",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    c.set_defaults(func=_cmd_reference)
    add_pump_parsers(sub)
    add_sweep_parser(sub)
    add_ring_parser(sub)
    add_breakdown_parser(sub)
    return p


def _interruptible() -> None:
    """Let SIGINT interrupt the command even when it was started with SIGINT ignored (a background job of a
    non-interactive shell inherits it ignored): it then stops cleanly (records kept, exit 130, rerun to resume)
    instead of running to its end. An explicit handler the caller installed is kept."""
    import signal

    try:
        if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    except (ValueError, OSError, AttributeError):  # not the main thread, or no SIGINT on this platform
        pass


def main(argv=None) -> int:
    if argv is None:   # the command line (not a library call of main): SIGINT always interrupts
        _interruptible()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    apply_figure_format(args)
    limit_threads()  # one BLAS thread at run time (ehdflow.threads)
    plain_warnings()
    return exit_code(args.func)(args)
