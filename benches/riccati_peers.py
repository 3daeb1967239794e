"""Run peers' Riccati test sets with lqgltr's native solver and with SciPy: the
residual each reaches on every case, and the random patterns native solves where SciPy's
answer is refused.

    python benches/riccati_peers.py --quick              # < 30 s
    python benches/riccati_peers.py                      # full run, a few minutes
    python benches/riccati_peers.py --json failures.json

The cases are ``tests/riccati_peers.py``: SciPy's CAREX / DAREX / generalized
cases and MatrixEquations.jl's random patterns (``--seeds`` draws per pattern
and dimension).  Every case is solved by

* ``scipy``  -- ``scipy.linalg.solve_{continuous,discrete}_are`` directly,
  with ``e=`` / ``s=`` when the case has them;
* ``native`` -- ``lqgltr.care/dare(..., method="native")`` with ``s=`` / ``e=``,
  skipped (and said so) for complex data;
* ``pkg``    -- ``lqgltr.care/dare(..., method="scipy")``, the package's
  wrapper of SciPy, on the same cases as native.

For each: the outcome (error class and message, or the solution), the relative
residual of ``tests/riccati_peers.relative_residual`` (the package's
definition extended to S / E), whether the closed loop is stabilising, and
the relative forward difference ``|X_native - X_scipy|_F / |X_scipy|_F`` (and
the error against the exact solution where the collection has one).

SciPy *solves* a case when it returns an X with residual <= 1e-8 whose closed
loop is stabilising.  Native *fails* such a case when it raises, returns a
non-stabilising X, or a residual above ``max(10 * scipy's, 1e-13)``.  When it
fails, native is run again on ``Q + 1e-10 I`` and warm started from SciPy's X
(``x0=``), to tell the fixer whether a fallback would have helped.

A returned X is *wrong without error* when it is not finite, not stabilising,
or has residual > 1e-8.  ``--json PATH`` writes every failure (with the
``(pattern, n, p, m, seed)`` that regenerates a random case) and the summary.
"""

from __future__ import annotations

import argparse
import collections
import faulthandler
import json
import pathlib
import platform
import sys
import time
import warnings

import numpy as np
import scipy
import scipy.linalg

import lqgltr

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "tests"))
import riccati_peers as rp  # noqa: E402

SOLVED_RES = 1e-8     # "SciPy solves": residual at most this, and stabilising
FLOOR = 1e-13         # native may be above 10 x SciPy's residual up to this


def _short(exc):
    msg = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {msg[:160]}"


def _bucket(err):
    """A short class for an error message, for the counts."""
    if err is None:
        return None
    low = err.lower()
    if "diverged" in low:
        return "doubling diverged"
    if "not positive definite" in low:
        return "R not positive definite"
    if "complex" in low:
        return "complex rejected"
    if "stalled" in low or "convergence" in low.split(":")[0]:
        return "Newton stalled"
    if "no stabilising" in low or "nostabilizing" in low.replace(" ", ""):
        return "no stabilising solution"
    return err.split(":")[0]


def _assess(case, x):
    """Residual, margin, stabilising, finite, symmetry of a returned X."""
    x = np.asarray(x)
    finite = bool(x.shape == case["q"].shape and np.all(np.isfinite(x)))
    res = rp.relative_residual(case, x) if finite else float("inf")
    _, margin, stab = rp.closed_loop(case, x) if finite else (None, float("nan"), False)
    nx = np.linalg.norm(x) if finite else float("nan")
    sym = float(np.linalg.norm(x - x.conj().T) / nx) if finite and nx > 0 else 0.0
    good = finite and stab and res <= SOLVED_RES
    out = dict(status="ok" if good else "wrong", residual=res, margin=margin,
               stabilising=bool(stab), finite=finite, asym=sym, error=None)
    if case["x_ref"] is not None and finite:
        xr = case["x_ref"]
        out["err_vs_exact"] = float(np.linalg.norm(x - xr) / max(np.linalg.norm(xr), 1e-300))
    return out


def _timed(fn):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            x = fn()
            exc = None
        except Exception as e:  # noqa: BLE001 -- every failure is data here
            x, exc = None, e
    return x, exc, time.perf_counter() - t0


def run_scipy(case):
    solver = scipy.linalg.solve_discrete_are if case["kind"] == "dare" else scipy.linalg.solve_continuous_are
    kw = {}
    if case["e"] is not None:
        kw["e"] = case["e"]
    if case["s"] is not None:
        kw["s"] = case["s"]
    x, exc, dt = _timed(lambda: solver(case["a"], case["b"], case["q"], case["r"], **kw))
    if exc is not None:
        return dict(status="error", error=_short(exc), time=dt), None
    out = _assess(case, x)
    out["time"] = dt
    return out, np.asarray(x)


def _lqgltr(case, method, q=None, x0=None):
    fn = lqgltr.dare if case["kind"] == "dare" else lqgltr.care
    kw = dict(method=method, return_info=True)
    if x0 is not None:
        kw["x0"] = x0
    for k in ("s", "e"):
        if case[k] is not None:
            kw[k] = case[k]
    res, exc, dt = _timed(lambda: fn(case["a"], case["b"], case["q"] if q is None else q, case["r"], **kw))
    if exc is not None:
        return dict(status="error", error=_short(exc), time=dt), None
    x, info = res
    out = _assess(case, x)
    out.update(time=dt, reported_residual=float(info.residual), iterations=info.iterations)
    return out, np.asarray(x)


def evaluate(case):
    """Run one case with every solver; return a JSON-able record (and nothing else)."""
    rec = {k: case.get(k) for k in ("name", "group", "kind", "note", "expect", "scipy_xfail",
                                    "pattern", "seed", "n", "p", "m", "singular_q")}
    rec["dims"] = dict(n=int(case["a"].shape[0]), m=int(case["b"].shape[1]))
    rec["scipy"], xs = run_scipy(case)
    ok, why = rp.supported_by_native(case)
    if not ok:
        rec["native"] = rec["pkg"] = dict(status="skipped", error=why)
        rec["verdict"] = _verdict(rec)
        return rec
    rec["native"], xn = _lqgltr(case, "native")
    rec["pkg"], _ = _lqgltr(case, "scipy")
    if xn is not None and xs is not None and np.linalg.norm(xs) > 0:
        rec["native"]["diff_vs_scipy"] = float(np.linalg.norm(xn - xs) / np.linalg.norm(xs))
    rec["verdict"] = _verdict(rec)
    if rec["verdict"]["native_fails"]:
        n = case["a"].shape[0]
        diag = {}
        d, _ = _lqgltr(case, "native", q=case["q"] + 1e-10 * np.eye(n))
        # residual and stability of the regularised solution on the original data
        diag["q_plus_1e-10I"] = {k: d.get(k) for k in ("status", "error", "residual", "stabilising")}
        d, _ = _lqgltr(case, "native", x0=xs)
        diag["warm_from_scipy"] = {k: d.get(k) for k in ("status", "error", "residual", "stabilising")}
        rec["diagnostics"] = diag
    return rec


def _verdict(rec):
    s, nat, pkg = rec["scipy"], rec["native"], rec["pkg"]
    scipy_solves = s["status"] == "ok"
    v = dict(scipy_solves=scipy_solves, native_fails=False, native_class=None,
             scipy_wrong_no_error=s["status"] == "wrong",
             pkg_wrong_no_error=pkg["status"] == "wrong")
    if nat["status"] == "skipped":
        v["native_class"] = "skipped"
        return v
    if nat["status"] == "error":
        v["native_class"] = "refused: " + _bucket(nat["error"])
    elif not nat["finite"]:
        v["native_class"] = "non-finite"
    elif not nat["stabilising"]:
        v["native_class"] = "not stabilising"
    elif scipy_solves and nat["residual"] > max(10 * s["residual"], FLOOR):
        v["native_class"] = "residual > max(10x scipy, 1e-13)"
    elif nat["residual"] > SOLVED_RES:
        v["native_class"] = "residual > 1e-8"
    else:
        v["native_class"] = "ok"
    v["native_fails"] = scipy_solves and v["native_class"] != "ok"
    v["native_wrong_no_error"] = nat["status"] == "wrong"
    return v


# ------------------------------------------------------------------ report


def _e(x):
    if x is None:
        return "-"
    if isinstance(x, float) and not np.isfinite(x):
        return "inf" if x > 0 else ("nan" if x != x else "-inf")
    return f"{x:.1e}"


def _cell(o):
    if o["status"] == "skipped":
        return "skip"
    if o["status"] == "error":
        return "ERR " + _bucket(o["error"])[:22]
    flag = "" if o["status"] == "ok" else ("!stab " if not o.get("stabilising") else "!res ")
    return f"{flag}{_e(o['residual'])}"


def print_fixed(records):
    hdr = (f"{'case':<28}{'n':>4}{'m':>4}  {'scipy':<16}{'native':<30}{'pkg (method=scipy)':<28}"
           f"{'|Xn-Xs|/|Xs|':>13}{'exact err s/n':>18}  verdict")
    print(hdr)
    print("-" * len(hdr))
    for r in records:
        diff = r["native"].get("diff_vs_scipy")
        v = r["verdict"]
        tag = v["native_class"] or ""
        if r["expect"] != "solve":
            tag = f"[expect {r['expect']}] " + tag
        if r.get("scipy_xfail"):
            tag += f" (SciPy xfail: {r['scipy_xfail']})"
        ex = ""
        if "err_vs_exact" in r["scipy"] or "err_vs_exact" in r["native"]:
            ex = f"{_e(r['scipy'].get('err_vs_exact'))}/{_e(r['native'].get('err_vs_exact'))}"
        print(f"{r['name']:<28}{r['dims']['n']:>4}{r['dims']['m']:>4}  {_cell(r['scipy']):<16}"
              f"{_cell(r['native']):<30}{_cell(r['pkg']):<28}{_e(diff):>13}{ex:>18}  {tag}")


def summarise_random(records):
    rows = collections.OrderedDict()
    for r in records:
        key = (r["pattern"], f"n{r['n']}p{r['p']}m{r['m']}")
        row = rows.setdefault(key, collections.Counter(cases=0))
        v = r["verdict"]
        row["cases"] += 1
        row["scipy_ok"] += v["scipy_solves"]
        row["scipy_wrong"] += v["scipy_wrong_no_error"]
        if v["native_class"] == "skipped":
            row["skipped"] += 1
            continue
        row["native_run"] += 1
        if v["scipy_solves"]:
            cls = v["native_class"]
            if cls.startswith("refused"):
                row["refused"] += 1
                if "diverged" in cls:
                    row["diverged"] += 1
            elif cls == "ok":
                row["ok"] += 1
            elif cls == "not stabilising" or cls == "non-finite":
                row["notstab"] += 1
            else:
                row["worse"] += 1
        row["pkg_wrong"] += v["pkg_wrong_no_error"]
        res = r["native"].get("residual")
        if res is not None and np.isfinite(res):
            row["max_res"] = max(row.get("max_res", 0.0), res)
        d = r["native"].get("diff_vs_scipy")
        if d is not None and np.isfinite(d):
            row["max_diff"] = max(row.get("max_diff", 0.0), d)
    return rows


def print_random(rows):
    hdr = (f"{'pattern':<24}{'dims':<11}{'cases':>6}{'sp ok':>6}{'sp bad':>7}{'skip':>5}"
           f"{'nat ok':>7}{'refus':>6}{'(div)':>6}{'worse':>6}{'!stab':>6}{'max res':>9}"
           f"{'max diff':>9}{'pkg bad':>8}")
    print(hdr)
    print("-" * len(hdr))
    for (pat, dims), c in rows.items():
        print(f"{pat:<24}{dims:<11}{c['cases']:>6}{c['scipy_ok']:>6}{c['scipy_wrong']:>7}{c['skipped']:>5}"
              f"{c['ok']:>7}{c['refused']:>6}{c['diverged']:>6}{c['worse']:>6}{c['notstab']:>6}"
              f"{_e(c.get('max_res')):>9}{_e(c.get('max_diff')):>9}{c['pkg_wrong']:>8}")


def claims(records):
    """Counts of the random patterns by outcome, native against SciPy (each a dict of counts)."""
    out = {}
    rnd = [r for r in records if r["group"] == "me-random" and r["native"]["status"] != "skipped"]
    for n in sorted({r["n"] for r in rnd}):
        for label, pick in (("singular Q (Q = 0 or rank p < n)", lambda r: r["singular_q"]),
                            ("Q = 0", lambda r: r["note"].startswith("Q = 0"))):
            sub = [r for r in rnd if r["n"] == n and pick(r)]
            easy = [r for r in sub if r["scipy"]["status"] == "ok" and r["scipy"]["residual"] <= 2e-12]
            div = [r for r in easy
                   if r["native"]["status"] == "error" and "diverged" in r["native"]["error"]]
            others = [r for r in sub if r["scipy"]["status"] == "ok" and r["native"]["status"] != "error"]
            hi = [r for r in others if r["native"]["residual"] > max(10 * r["scipy"]["residual"], FLOOR)]
            band = [r for r in others
                    if r["scipy"]["residual"] <= 1e-11 and r["native"]["residual"] >= 1e-10]
            diffs = [r["native"]["diff_vs_scipy"] for r in hi if r["native"].get("diff_vs_scipy") is not None]
            diag = lambda r, k: r.get("diagnostics", {}).get(k, {}).get("status") == "ok"  # noqa: E731
            out[f"n={n}, {label}"] = dict(
                cases=len(sub),
                scipy_residual_le_2e12=len(easy),
                native_diverged=len(div),
                native_diverged_pct=round(100.0 * len(div) / max(len(easy), 1), 2),
                diverged_solved_with_q_plus_1e10=sum(diag(r, "q_plus_1e-10I") for r in div),
                diverged_solved_warm_from_scipy=sum(diag(r, "warm_from_scipy") for r in div),
                native_returned_scipy_ok=len(others),
                native_residual_above_max_10x_scipy_1e13=len(hi),
                native_residual_above_pct=round(100.0 * len(hi) / max(len(others), 1), 2),
                native_ge_1e10_where_scipy_le_1e11=len(band),
                native_residual_range_of_those=[min((r["native"]["residual"] for r in hi), default=None),
                                                max((r["native"]["residual"] for r in hi), default=None)],
                scipy_residual_max_of_those=max((r["scipy"]["residual"] for r in hi), default=None),
                max_diff_vs_scipy_of_those=max(diffs, default=None),
            )
    sing_r = [r for r in records if r["name"] in ("scipy:darex03", "scipy:darex04")]
    out["singular_R_darex"] = {r["name"]: dict(scipy=r["verdict"]["scipy_solves"],
                                               native=r["native"].get("error") or r["verdict"]["native_class"],
                                               pkg=r["pkg"].get("error") or r["pkg"]["status"])
                               for r in sing_r}
    pkgbad = [r for r in records if r["verdict"]["pkg_wrong_no_error"]]
    out["pkg_scipy_wrong_no_error"] = dict(
        count=len(pkgbad),
        fixed_cases=[dict(name=r["name"], residual=r["pkg"]["residual"], stabilising=r["pkg"]["stabilising"])
                     for r in pkgbad if r["group"] != "me-random"],
        random_cases=sum(r["group"] == "me-random" for r in pkgbad),
        max_residual=max((r["pkg"]["residual"] for r in pkgbad), default=None),
    )
    return out


def print_claims(cl):
    print("\nRandom patterns that native solves (sp = SciPy):")
    hdr = (f"  {'subset':<42}{'cases':>6}{'sp<=2e-12':>10}{'diverged':>9}{'%':>6}{'fixed Q+1e-10I/warm':>21}"
           f"{'returned':>9}{'res>max(10sp,1e-13)':>20}{'%':>6}  {'their native residuals':<20}{'sp max':>9}"
           f"{'max diff':>9}")
    print(hdr)
    for k, v in cl.items():
        if not k.startswith("n="):
            continue
        lo, hi = v["native_residual_range_of_those"]
        rng = f"{_e(lo)} .. {_e(hi)}" if lo is not None else "-"
        print(f"  {k:<42}{v['cases']:>6}{v['scipy_residual_le_2e12']:>10}{v['native_diverged']:>9}"
              f"{v['native_diverged_pct']:>6.1f}"
              f"{str(v['diverged_solved_with_q_plus_1e10']) + '/' + str(v['diverged_solved_warm_from_scipy']):>21}"
              f"{v['native_returned_scipy_ok']:>9}{v['native_residual_above_max_10x_scipy_1e13']:>20}"
              f"{v['native_residual_above_pct']:>6.1f}  {rng:<20}{_e(v['scipy_residual_max_of_those']):>9}"
              f"{_e(v['max_diff_vs_scipy_of_those']):>9}")
    print("  singular-R DAREX:")
    for name, v in cl["singular_R_darex"].items():
        print(f"    {name}: scipy solves {v['scipy']}; native: {v['native']}; method='scipy': {v['pkg']}")
    p = cl["pkg_scipy_wrong_no_error"]
    print(f"  method='scipy' returned a wrong X without error: {p['count']} cases "
          f"(max residual {_e(p['max_residual'])}; {p['random_cases']} random)")
    for f in p["fixed_cases"]:
        print(f"    {f['name']}: residual {_e(f['residual'])}, stabilising {f['stabilising']}")


def totals(records):
    t = collections.Counter()
    for r in records:
        v = r["verdict"]
        g = "random" if r["group"] == "me-random" else "fixed"
        t[f"{g}: cases"] += 1
        t[f"{g}: scipy solves"] += v["scipy_solves"]
        t[f"{g}: scipy wrong X without error"] += v["scipy_wrong_no_error"]
        if v["native_class"] == "skipped":
            t[f"{g}: native skipped (S / E / complex)"] += 1
            t[f"{g}: native skipped, scipy solves"] += v["scipy_solves"]
            continue
        t[f"{g}: native run"] += 1
        t[f"{g}: native run, scipy solves"] += v["scipy_solves"]
        if v["native_fails"]:
            t[f"{g}: native fails where scipy solves"] += 1
            t[f"{g}:   - {v['native_class']}"] += 1
        if not v["scipy_solves"] and v["native_class"] == "ok":
            t[f"{g}: native ok where scipy does not"] += 1
        if not v["scipy_solves"] and r["expect"] == "solve" and v["native_class"] != "ok":
            t[f"{g}: neither solves (a stabilising solution exists)"] += 1
        t[f"{g}: pkg method=scipy wrong X without error"] += v["pkg_wrong_no_error"]
        t[f"{g}: native wrong X without error"] += v.get("native_wrong_no_error", False)
    return t


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(type(o))


def _clean(x):
    if isinstance(x, float) and not np.isfinite(x):
        return repr(x)
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small subset (< 30 s)")
    ap.add_argument("--seeds", type=int, default=None,
                    help="random draws per pattern and dimension (default 100, --quick 3)")
    ap.add_argument("--seed0", type=int, default=0, help="first seed")
    ap.add_argument("--json", metavar="PATH", help="write failures and summary as JSON")
    ap.add_argument("--timeout", type=float, default=300.0,
                    help="abort (with a traceback) if one case takes longer, seconds")
    ap.add_argument("--no-random", action="store_true", help="fixed cases only")
    ap.add_argument("-k", metavar="SUBSTR", help="only cases whose name contains SUBSTR")
    args = ap.parse_args(argv)
    nseeds = args.seeds if args.seeds is not None else (3 if args.quick else 100)

    t0 = time.perf_counter()
    fixed = rp.scipy_cases() + rp.mequations_fixed()
    if args.quick:  # the 421 x 421 CAREX #20 alone takes seconds
        fixed = [c for c in fixed if c["a"].shape[0] <= 100]
    seeds = range(args.seed0, args.seed0 + nseeds)
    rand = [] if args.no_random else rp.mequations_random(seeds)
    records = []
    for case in list(fixed) + [None] + list(rand):
        if case is None:
            continue
        if args.k and args.k not in case["name"]:
            continue
        faulthandler.dump_traceback_later(args.timeout, exit=True)
        records.append(evaluate(case))
        faulthandler.cancel_dump_traceback_later()
    elapsed = time.perf_counter() - t0

    fixed_recs = [r for r in records if r["group"] != "me-random"]
    rand_recs = [r for r in records if r["group"] == "me-random"]
    print(f"lqgltr {getattr(lqgltr, '__version__', '?')}, SciPy {scipy.__version__}, numpy {np.__version__}; "
          f"{len(records)} cases in {elapsed:.1f} s")
    print(f"sources: {rp.SCIPY_SOURCE}\n         {rp.MEQ_SOURCE}")
    if rp.unavailable():
        print(f"left out (installed SciPy ships no test data): {', '.join(rp.unavailable())}")
    print("cells: residual of the returned X (!stab = not stabilising, !res = residual > 1e-8), "
          "ERR = raised, skip = complex data (lqgltr is real-only)\n")
    if fixed_recs:
        print_fixed(fixed_recs)
        print()
    if rand_recs:
        print(f"MatrixEquations.jl patterns, seeds {seeds.start}..{seeds.stop - 1} "
              "(sp = scipy; refus/worse/!stab counted where scipy solves; pkg bad = method='scipy' "
              "returned a wrong X without error)")
        print_random(summarise_random(rand_recs))
        print()
    tot = totals(records)
    print("Totals")
    for k, v in tot.items():
        print(f"  {k:<56}{v:>7}")
    cl = claims(records)
    print_claims(cl)

    if args.json:
        fails = [r for r in records
                 if r["verdict"]["native_fails"] or r["verdict"]["scipy_wrong_no_error"]
                 or r["verdict"]["pkg_wrong_no_error"] or r["verdict"].get("native_wrong_no_error")
                 or (r["verdict"]["native_class"] == "skipped" and r["verdict"]["scipy_solves"]
                     and r["group"] != "me-random")
                 or r["scipy"]["status"] == "error" and r["expect"] == "solve"]
        for r in fails:
            if r["group"] == "me-random":
                r["reproduce"] = (f"tests/riccati_peers.py: mequations_case({r['pattern']!r}, "
                                  f"{r['n']}, {r['p']}, {r['m']}, {r['seed']})")
            else:
                r["reproduce"] = f"tests/riccati_peers.py: case named {r['name']!r}"
        doc = dict(
            meta=dict(argv=sys.argv[1:], seeds=[seeds.start, seeds.stop - 1] if rand_recs else None,
                      elapsed_s=elapsed, python=platform.python_version(), numpy=np.__version__,
                      scipy=scipy.__version__, sources=[rp.SCIPY_SOURCE, rp.MEQ_SOURCE],
                      unavailable=rp.unavailable(),
                      criteria=dict(scipy_solves=f"residual <= {SOLVED_RES} and stabilising",
                                    native_fails=f"raises, not stabilising, or residual > "
                                                 f"max(10 x scipy, {FLOOR})")),
            totals=dict(tot), claims=cl, failures=fails)
        pathlib.Path(args.json).write_text(json.dumps(_clean(doc), indent=1, default=_json_default))
        print(f"\nwrote {len(fails)} records to {args.json}")


if __name__ == "__main__":
    main()
