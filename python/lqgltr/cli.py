"""Command line: ``lqgltr <command> [options]`` (also ``python -m lqgltr``).

Sub-commands are registered in :data:`COMMANDS`; to add one, write a function
``_add_<name>(subparsers)`` that creates its parser and sets ``func`` to a
callable ``args -> int`` (exit status), and append it to :data:`COMMANDS`.

Commands
--------
reproduce
    Run the paper's simulation study (section 7): six cases, Monte Carlo over seeds,
    figures, ``results.json`` and ``report.md`` in ``--out`` (default
    ``./lqgltr-report``); the results table is printed.
ltr
    Write the loop-transfer-recovery figures (singular values of ``Φ`` and
    ``G·K`` in shift, delta and continuous form, the predictor-based
    controller, and the ``Ts → 0`` convergence) as PNG files to ``--out``.
"""

from __future__ import annotations

import argparse
import os
import sys

__all__ = ["main", "build_parser", "COMMANDS"]


def _out_dir(text):
    """argparse type of ``--out``: a directory that exists or can be created."""
    if not text:
        raise argparse.ArgumentTypeError("expected a directory path, got an empty string")
    if os.path.exists(text):
        if not os.path.isdir(text):
            raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
        return text
    parent = os.path.dirname(os.path.abspath(text))
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise argparse.ArgumentTypeError(
            f"cannot create {text!r}: {parent!r} is not a directory"
        )
    return text


def _dpi(text):
    """argparse type of ``--dpi``: an integer in ``1 … plots.MAX_DPI``."""
    from .plots import MAX_DPI

    v = _positive_int(text)
    if v > MAX_DPI:
        raise argparse.ArgumentTypeError(f"expected a resolution of at most {MAX_DPI} dpi, got {v}")
    return v


def _run_ltr(args):
    from .plots import ltr_figures

    paths = ltr_figures(args.out, dpi=args.dpi)
    for p in paths:
        print(p)
    return 0


def _add_ltr(subparsers):
    p = subparsers.add_parser(
        "ltr",
        help="LTR figures: singular values of Φ and G·K (shift, delta, continuous), Ts → 0",
        description="Write the loop transfer recovery figures of sections 3-5 of the paper "
        "(nominal plant, full plant of section 7, a 2x2 example, Ts -> 0 convergence).",
    )
    p.add_argument("--out", required=True, type=_out_dir, metavar="DIR",
                   help="output directory (created)")
    p.add_argument("--dpi", type=_dpi, default=110, help="resolution of the PNGs (default 110)")
    p.set_defaults(func=_run_ltr)


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def _run_reproduce(args):
    from .paper import reproduce

    try:
        reproduce(
            out=args.out,
            seeds=args.seeds,
            sensitivity=not args.no_sensitivity,
            sensitivity_seeds=args.sensitivity_seeds,
            ltr_figures=not args.no_ltr,
            progress=not args.quiet,
            threads=args.threads,
        )
    except KeyboardInterrupt:
        print("interrupted: nothing was written for the unfinished runs", file=sys.stderr)
        return 130
    return 0


def _add_reproduce(subparsers):
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's simulation study (figures, results.json, report.md)",
        description="Run the six cases of the paper's section 7 (continuous-time LQG/LTR tuned by the "
        "delta model, delta model, shift model; Ts = 0.5 and 0.2) as a Monte Carlo study and write "
        "figures, results.json and report.md.",
    )
    p.add_argument("--out", default="lqgltr-report", type=_out_dir, metavar="DIR",
                   help="output directory (created; default ./lqgltr-report)")
    p.add_argument("--seeds", type=_positive_int, default=200, metavar="N",
                   help="Monte Carlo seeds per case (default 200)")
    p.add_argument("--sensitivity-seeds", type=_positive_int, default=None, metavar="N",
                   help="seeds per run of the sensitivity table (default: --seeds)")
    p.add_argument("--no-sensitivity", action="store_true", help="skip the sensitivity table")
    p.add_argument("--no-ltr", action="store_true", help="skip the LTR pictures")
    p.add_argument("--threads", type=_positive_int, default=None, help="Monte Carlo threads (default: all cores)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run_reproduce)


COMMANDS = [_add_reproduce, _add_ltr]
"""Functions that each add one sub-command to the parser."""


def build_parser():
    """The :class:`argparse.ArgumentParser` with every sub-command of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="lqgltr",
        description="Adaptive LQG control with loop transfer recovery (shift, delta and "
        "continuous time).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv=None):
    """Entry point of the ``lqgltr`` console script.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status (``0`` on success; argparse exits with ``2`` on bad usage).
    """
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
