"""Command line: ``lqgltr <command> [options]`` (also ``python -m lqgltr``).

Sub-commands are registered in :data:`COMMANDS`; to add one, write a function
``_add_<name>(subparsers)`` that creates its parser and sets ``func`` to a
callable ``args -> int`` (exit status), and append it to :data:`COMMANDS`.

Commands
--------
ltr
    Write the loop-transfer-recovery figures (singular values of ``Φ`` and
    ``G·K`` in shift, delta and continuous form, the predictor-based
    controller, and the ``Ts → 0`` convergence) as PNG files to ``--out``.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main", "build_parser", "COMMANDS"]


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
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNGs (default 110)")
    p.set_defaults(func=_run_ltr)


COMMANDS = [_add_ltr]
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
