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
sweep
    ``lqgltr sweep STUDY.toml --out DIR`` runs a study (grid × seeds, the schema of
    ``lqgltr._study.load_study``) with :func:`lqgltr.sweep` into ``DIR``, here or on
    a Dask cluster (``--scheduler ADDRESS``, or ``--workers N`` local worker processes),
    resuming what ``DIR`` already holds; ``lqgltr sweep --plot DIR`` writes its figures
    and ``summary.csv`` to ``DIR/figures``.

Every command that writes figures takes ``--dpi N`` (default 110, at most
``lqgltr.plots.MAX_DPI``); ``lqgltr --version`` prints the version.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any, Optional, Sequence

__all__ = ["main", "build_parser", "COMMANDS"]


def _out_dir(text: str) -> str:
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


def _dpi(text: str) -> int:
    """argparse type of ``--dpi``: an integer in ``1 … plots.MAX_DPI``."""
    from .plots import MAX_DPI

    v = _positive_int(text)
    if v > MAX_DPI:
        raise argparse.ArgumentTypeError(f"expected a resolution of at most {MAX_DPI} dpi, got {v}")
    return v


def _run_ltr(args: argparse.Namespace) -> int:
    from .plots import ltr_figures

    paths = ltr_figures(args.out, dpi=args.dpi)
    for p in paths:
        print(p)
    return 0


def _add_ltr(subparsers: Any) -> None:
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


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def _run_reproduce(args: argparse.Namespace) -> int:
    from .errors import InputError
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
            dpi=args.dpi,
            fast_sampling=not args.no_fast_sampling,
            fast_sampling_seeds=args.fast_sampling_seeds,
            robustness=not args.no_robustness,
            robustness_seeds=args.robustness_seeds,
        )
    except InputError as exc:
        return _usage_error(str(exc), "reproduce")
    except KeyboardInterrupt:
        print("interrupted: nothing was written for the unfinished runs", file=sys.stderr)
        return 130
    return 0


def _add_reproduce(subparsers: Any) -> None:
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
    p.add_argument("--no-fast-sampling", action="store_true",
                   help="skip the fast-sampling study (the plant at Ts = 0.5 ... 0.001, docs/fast_sampling.md)")
    p.add_argument("--fast-sampling-seeds", type=_positive_int, default=8, metavar="N",
                   help="seeds per rate and formulation of the fast-sampling study (default 8)")
    p.add_argument("--no-robustness", action="store_true",
                   help="skip the robustness section (disk margins of the frozen loop over time, docs/robustness.md)")
    p.add_argument("--robustness-seeds", type=_positive_int, default=4, metavar="N",
                   help="runs per case of the robustness section (default 4)")
    p.add_argument("--threads", type=_positive_int, default=None, help="Monte Carlo threads (default: all cores)")
    p.add_argument("--dpi", type=_dpi, default=110, help="resolution of the PNGs (default 110)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run_reproduce)


def _usage_error(message: str, command: str = "sweep") -> int:
    """A usage error found after parsing: message on stderr, exit status 2 (as argparse)."""
    print(f"lqgltr {command}: error: {message}", file=sys.stderr)
    return 2


def _run_sweep_plot(args: argparse.Namespace) -> int:
    from . import _study
    from .errors import InputError
    from .plots import sweep_figures

    try:
        df = _study.load_sweep(args.plot, partial=args.partial)
    except InputError as exc:
        return _usage_error(str(exc))
    fig_dir = args.out or os.path.join(args.plot, "figures")
    os.makedirs(fig_dir, exist_ok=True)
    summary = _study.summarize(df)
    csv = os.path.join(fig_dir, "summary.csv")
    summary.to_csv(csv, index=False)
    paths = sweep_figures(df, fig_dir, dpi=args.dpi)
    for p in [csv] + paths:
        print(p)
    if not paths:
        print("(no numeric grid axis with more than one value: no figure)", file=sys.stderr)
    return 0


def _run_sweep(args: argparse.Namespace) -> int:
    if args.plot is not None:
        if args.study is not None or args.scheduler or args.workers:
            return _usage_error("--plot DIR takes no STUDY, --scheduler or --workers")
        return _run_sweep_plot(args)
    if args.study is None:
        return _usage_error("give STUDY.toml and --out DIR to run a study, or --plot DIR to draw one")
    if args.out is None:
        return _usage_error("--out DIR is required to run a study")
    if args.scheduler and args.workers:
        return _usage_error("--scheduler and --workers exclude each other")
    if not os.path.isfile(args.study):
        return _usage_error(f"{args.study!r} is not a file")
    from . import _study
    from .errors import InputError

    try:
        study = _study.load_study(args.study)
    except InputError as exc:
        return _usage_error(str(exc))
    cluster = client = None
    try:
        if args.scheduler or args.workers:
            try:
                from distributed import Client, LocalCluster
            except ImportError:
                return _usage_error("--scheduler and --workers need Dask: pip install 'lqgltr[dask]'")
            if args.workers:
                cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
                client = Client(cluster)
            else:
                try:
                    client = Client(args.scheduler, timeout=args.timeout)
                except (OSError, TimeoutError, ValueError) as exc:  # ValueError: not an address
                    return _usage_error(f"cannot reach the scheduler at {args.scheduler}: {exc}")
        try:
            df = _study.sweep(study["plant"], study["grid"], study["seeds"], client=client, out=args.out,
                              chunk=study["chunk"], progress=not args.quiet, threads=args.threads,
                              **study["fixed"])
        except InputError as exc:
            return _usage_error(str(exc))
        except KeyboardInterrupt:
            parts = os.path.join(args.out, _study.PARTS_DIR)
            n = len([f for f in os.listdir(parts) if f.startswith("part-")]) if os.path.isdir(parts) else 0
            print(f"interrupted: {n} chunk(s) are in {args.out}; run the same command again to resume",
                  file=sys.stderr)
            return 130
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    summary = _study.summarize(df)
    print(summary.to_string(index=False, max_rows=60))
    print(f"{len(df)} runs in {args.out} (lqgltr sweep --plot {args.out} draws them)")
    return 0


def _add_sweep(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a study (grid x seeds, TOML) here or on a Dask cluster, resumable; or plot one",
        description="Run the study in STUDY.toml (plant(s), grid, seeds, fixed keywords; see the README, "
        "'Studies') into DIR as a Parquet dataset, resuming what DIR already holds; or, with --plot DIR, "
        "write the figures and summary.csv of a finished study to DIR/figures.",
    )
    p.add_argument("study", nargs="?", metavar="STUDY.toml", help="the study to run")
    p.add_argument("--out", type=_out_dir, metavar="DIR",
                   help="results directory (created; with --plot: the figures directory)")
    p.add_argument("--plot", type=_out_dir, metavar="DIR", help="draw the study in DIR instead of running one")
    p.add_argument("--partial", action="store_true", help="with --plot: draw an unfinished study")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786)")
    p.add_argument("--workers", type=_positive_int, metavar="N",
                   help="run on a local Dask cluster of N worker processes")
    p.add_argument("--timeout", type=_positive_int, default=30, metavar="S",
                   help="seconds to wait for the scheduler (default 30)")
    p.add_argument("--threads", type=_positive_int, default=None,
                   help="Rust threads per chunk (default: all cores here, 1 per Dask task)")
    p.add_argument("--dpi", type=_dpi, default=110, help="with --plot: resolution of the PNGs (default 110)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run_sweep)


COMMANDS = [_add_reproduce, _add_ltr, _add_sweep]
"""Functions that each add one sub-command to the parser."""


def build_parser() -> argparse.ArgumentParser:
    """The :class:`argparse.ArgumentParser` with every sub-command of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="lqgltr",
        description="Adaptive LQG control with loop transfer recovery (shift, delta and "
        "continuous time).",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"lqgltr {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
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
