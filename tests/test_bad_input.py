"""Bad and unusual input for every public function.

The expected behaviour is the specification's, not the current one:

* bad input raises the typed ``ValueError`` subclass of :mod:`lqgltr.errors` that names
  the problem (``ShapeError``, ``NonFiniteError``, ``InvalidParameterError``);
* a Riccati equation without a stabilising solution or ``det(HG) = 0`` raises the
  ``LinAlgError`` subclass (``NoStabilizingSolutionError``, ``SingularMatrixError``);
* legal but unusual input gives a finite result (or, where the result cannot be
  represented, a typed error) - never NaN/inf returned silently.

How the cases run
-----------------
Each case is a code string (an expression, or a block ending in ``return``) with the
exception class(es) it must raise and, with ``finite_ok``, the promise that a returned
result is finite (checked by ``_finite``).

* **In process** (:func:`run_case_in_process`, almost every case).  :data:`PRELUDE` is
  executed once, at import, into a base namespace (``lqgltr``, ``from lqgltr import *``,
  ``from lqgltr.errors import *``, the fixtures ``P3``, ``P3n``, ``F2``, ..., ``NAN``,
  ``INF``, ``STR`` and ``_finite``); every case gets a fresh copy of it, the fixtures
  (arrays, models) deep-copied, so a case cannot leak state into the next one.  The case
  runs under ``warnings.catch_warnings()`` with ``simplefilter("ignore")``.  Every
  ``BaseException`` is caught: a Rust panic (``pyo3_runtime.PanicException``, a
  ``BaseException``, not an ``Exception``), ``SystemExit`` or any exception other than the
  expected typed one fails *that case*, with its type and message.  ``KeyboardInterrupt``
  is re-raised, so Ctrl-C still stops pytest.
* **Hangs.**  A hung call cannot be killed in process, so *every* in-process case runs
  under a watchdog: ``faulthandler.dump_traceback_later(timeout, exit=True)`` is armed
  for the case's ``timeout`` (60 s unless the case says otherwise) and cancelled when it
  returns.  On a hang the watchdog dumps the traceback of every thread and exits the
  whole run with status 1: the run fails loudly rather than hanging CI, and the traceback
  names the case, because each case is compiled with the file name
  ``<bad-input case ID>``.  The dump goes to a duplicate of the real stderr taken with
  pytest's output capture suspended, so it is not lost with the captured output.  (The
  watchdog replaces a ``faulthandler_timeout`` of pytest's own for these tests.)
* **In a fresh interpreter** (:func:`run_case`, the cases in :data:`SMOKE`): the cases
  most likely to take the interpreter down rather than raise - allocations of
  astronomical size (huge orders, ``N``, recordings, thread counts; Rust aborts the
  process when an allocation fails) and the Rust estimator, controller and Riccati
  solver fed extreme values.  There an abort, a segfault or a hang (the ``timeout``) is
  a failed case, not a dead run.  :func:`test_subprocess_smoke` runs them; they do not
  run in process.

``LQGLTR_BAD_INPUT_LOG=path`` appends one line per case (``status``, code, outcome) to
``path``, for both runners; the status is the subprocess runner's exit code (0 passed,
3 wrong exception, 4 nothing raised, 5 non-finite result) and the in-process runner
reports the same codes.

The command-line cases call ``lqgltr.cli.main(argv)`` in process (exit status 2, a
message on stderr, no traceback); :data:`CLI_SMOKE` also run as ``python -c``.
"""

from __future__ import annotations

import contextlib
import copy
import faulthandler
import os
import subprocess
import sys
import textwrap
import types
import warnings

import pytest

PRELUDE = """
import sys, math, types, warnings
import numpy as np
import lqgltr
from lqgltr import *
from lqgltr.errors import *
from lqgltr.cli import main as cli_main
warnings.simplefilter("ignore")
class _Never(Exception):
    pass
P3 = ARMAX.from_continuous([1, 5], [1, 6, 11, 6], Ts=0.5)   # section 7 plant at Ts = 0.5
P3n = ARMAX(P3.a, P3.b, sigma2=0.1)                          # same, no Ts
F2 = np.array([[0.5, 1.0], [-0.2, 0.3]])
G2 = np.array([[0.0], [1.0]])
H2 = np.array([[1.0, 0.0]])
I2 = np.eye(2)
A2 = np.array([[0.0, 1.0], [-2.0, -3.0]])
B2 = np.array([[0.0], [1.0]])
C2 = np.array([[1.0, 1.0]])
NAN = float("nan")
INF = float("inf")
STR = "abc"

def _finite(r, path="result"):
    import dataclasses
    if r is None or isinstance(r, (str, bool)):
        return
    if isinstance(r, (int, float, np.floating, np.integer)):
        assert math.isfinite(float(r)), f"{path} = {r} is not finite"
        return
    if isinstance(r, np.ndarray):
        if r.dtype.kind in "fc":
            assert np.all(np.isfinite(r)), f"{path} has non-finite entries: {r.ravel()[:8]}"
        return
    if isinstance(r, dict):
        for k, v in r.items():
            _finite(v, f"{path}[{k!r}]")
        return
    if isinstance(r, (tuple, list)):
        for i, v in enumerate(r):
            _finite(v, f"{path}[{i}]")
        return
    if dataclasses.is_dataclass(r):
        # MonteCarloResult: a run flagged as diverged reports +inf statistics (documented),
        # never NaN; every other entry must be finite
        mask = getattr(r, "diverged", None)
        for f in dataclasses.fields(r):
            if f.name == "_events":
                continue  # an event's value is NaN where no single number triggered it (lqgltr.telemetry)
            v = getattr(r, f.name)
            if mask is not None and f.name in ("var", "ms", "ms_u"):
                v = np.asarray(v)
                assert not np.any(np.isnan(v)), f"{path}.{f.name} has NaN"
                assert np.all(np.isposinf(v[mask])), f"{path}.{f.name}: diverged runs must be +inf"
                v = v[~mask]
            _finite(v, f"{path}.{f.name}")
        return
    for name in ("A", "B", "C", "D", "F", "G", "H", "K", "var", "ms", "ms_u", "theta"):
        if hasattr(r, name):
            _finite(getattr(r, name), f"{path}.{name}")
"""

RUNNER = """
def __case():
{body}

try:
    __r = __case()
except {exc} as __e:
    print("TYPED", type(__e).__name__, ":", __e)
    sys.exit(0)
except BaseException as __e:
    print("WRONG", type(__e).__module__ + "." + type(__e).__qualname__, ":", str(__e)[:400])
    sys.exit(3)
if {finite_ok}:
    try:
        _finite(__r)
    except AssertionError as __e:
        print("NONFINITE", __e)
        sys.exit(5)
    print("FINITE")
    sys.exit(0)
print("NORAISE", repr(__r)[:300])
sys.exit(4)
"""


def _body(code):
    code = textwrap.dedent(code).strip("\n")
    lines = code.splitlines()
    if len(lines) == 1 and not lines[0].lstrip().startswith(("return", "raise", "for ", "if ")):
        lines = ["return " + lines[0]]
    return textwrap.indent("\n".join(lines), "    ")


def _exc_names(exc):
    """``exc`` (a name or a tuple of names) as the text of an ``except`` clause."""
    if isinstance(exc, (tuple, list)):
        return "(" + ", ".join(exc) + ",)"
    return exc


def _log(status, code, out):
    log = os.environ.get("LQGLTR_BAD_INPUT_LOG")
    if log:
        with open(log, "a") as fh:
            fh.write(f"{status}\t{code.strip()[:150]!r}\t{out[:300]}\n")


def _report(code, exc, status, out, stderr=""):
    """Log the outcome and fail the case unless ``status`` is 0 (the runner's exit codes)."""
    _log(status, code, out)
    if status == 0:
        return
    what = {
        3: f"raised the wrong exception: {out}",
        4: f"raised nothing (expected {exc}): {out}",
        5: f"returned a non-finite result silently: {out}",
    }.get(status, f"crashed (return code {status}): {out} {stderr[-800:]}")
    pytest.fail(f"{code.strip()!r}: {what}")


def run_case(code, exc, *, finite_ok=False, timeout=60):
    """Run ``code`` (an expression, or a block ending in ``return``) in a new interpreter.

    Passes if ``exc`` (a name or tuple of names from :mod:`lqgltr.errors`) is raised, or,
    with ``finite_ok``, if the call returns a finite result.
    """
    script = PRELUDE + RUNNER.format(body=_body(code), exc=_exc_names(exc),
                                     finite_ok=bool(finite_ok))
    try:
        p = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"hang: no result within {timeout} s for {code.strip()!r}")
    out = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ""
    _report(code, exc, p.returncode, out, p.stderr)


# ---------------------------------------------------------------------------
# in-process runner
# ---------------------------------------------------------------------------

_NAMESPACE: dict = {"__name__": "bad_input_case"}  # a script's globals, like ``-c``'s
with warnings.catch_warnings():  # PRELUDE's simplefilter("ignore") must not outlive it
    exec(compile(PRELUDE, "<bad-input prelude>", "exec"), _NAMESPACE)

_SHARED = (types.ModuleType, type, types.FunctionType, types.BuiltinFunctionType,
           str, bytes, int, float, complex, bool, type(None))
# the fixtures a case could mutate (arrays, models): deep-copied for every case
_COPIED = tuple(k for k, v in _NAMESPACE.items()
                if not k.startswith("__") and not isinstance(v, _SHARED))


def _fresh_namespace():
    ns = dict(_NAMESPACE)
    for k in _COPIED:
        ns[k] = copy.deepcopy(_NAMESPACE[k])
    return ns


# file descriptor of the real stderr for the watchdog's dump (set by _watchdog_stderr)
_WATCHDOG_FD = [None]


@pytest.fixture(scope="module", autouse=True)
def _watchdog_stderr(pytestconfig):
    """Duplicate the real stderr (capture suspended) so a watchdog dump is not lost."""
    capman = pytestconfig.pluginmanager.getplugin("capturemanager")
    suspended = capman.global_and_fixture_disabled() if capman else contextlib.nullcontext()
    try:
        with suspended:
            fd = os.dup(2)
    except OSError:
        fd = None
    _WATCHDOG_FD[0] = fd
    yield
    _WATCHDOG_FD[0] = None
    if fd is not None:
        os.close(fd)


def _watchdog_file():
    if _WATCHDOG_FD[0] is not None:
        return _WATCHDOG_FD[0]
    return sys.__stderr__ if sys.__stderr__ is not None else sys.stderr


def _type_name(e):
    t = type(e)
    return f"{getattr(t, '__module__', '?')}.{getattr(t, '__qualname__', t.__name__)}"


def _outcome(name, code, exc, finite_ok, timeout):
    """Run one case in this interpreter: ``(status, text)`` as :data:`RUNNER` reports them."""
    ns = _fresh_namespace()
    src = "def __case():\n" + _body(code) + "\n"
    exec(compile(src, f"<bad-input case {name}>", "exec"), ns)
    expected = eval(_exc_names(exc), ns)
    case = ns["__case"]
    faulthandler.dump_traceback_later(timeout, exit=True, file=_watchdog_file())
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                r = case()
            except KeyboardInterrupt:
                raise
            except expected as e:
                return 0, f"TYPED {type(e).__name__} : {e}"
            except BaseException as e:  # PanicException, SystemExit, any untyped error
                return 3, f"WRONG {_type_name(e)} : {str(e)[:400]}"
            if not finite_ok:
                return 4, f"NORAISE {repr(r)[:300]}"
            try:
                ns["_finite"](r)
            except AssertionError as e:
                return 5, f"NONFINITE {e}"
            except KeyboardInterrupt:
                raise
            except BaseException as e:  # a result _finite cannot inspect
                return 1, f"_finite raised {_type_name(e)} : {str(e)[:400]}"
            return 0, "FINITE"
    finally:
        faulthandler.cancel_dump_traceback_later()


def run_case_in_process(code, exc, *, finite_ok=False, timeout=60, name="case"):
    """Run ``code`` in this interpreter, under a watchdog of ``timeout`` seconds.

    The same contract as :func:`run_case`; ``name`` labels the case in a watchdog dump.
    """
    status, out = _outcome(name, code, exc, finite_ok, timeout)
    _report(code, exc, status, out)


def params(cases):
    """[(id, code, exc)] or [(id, code, exc, kwargs)] → pytest params (id, code, exc, kw)."""
    out = []
    for c in cases:
        kw = c[3] if len(c) > 3 else {}
        out.append(pytest.param(c[0], c[1], c[2], kw, id=c[0]))
    return out


SH, NF, IP = "ShapeError", "NonFiniteError", "InvalidParameterError"
NOSTAB, SING = "NoStabilizingSolutionError", "SingularMatrixError"
WRONGTYPE = ("InvalidParameterError", "ShapeError")  # None / str / object where an array goes
LINALG = ("NoStabilizingSolutionError", "ConvergenceError", "SingularMatrixError")
TYPED = ("InputError", "RiccatiError", "SingularMatrixError", "DivergenceError")
FIN = {"finite_ok": True}

# ============================================================================
# models
# ============================================================================

MODELS = [
    # StateSpace
    ("ss-A-nan", "StateSpace([[NAN]], [[1.0]], [[1.0]])", NF),
    ("ss-A-inf", "StateSpace([[INF]], [[1.0]], [[1.0]])", NF),
    ("ss-B-nan", "StateSpace(A2, [[NAN], [1.0]], C2)", NF),
    ("ss-C-inf", "StateSpace(A2, B2, [[1.0, INF]])", NF),
    ("ss-D-nan", "StateSpace(A2, B2, C2, [[NAN]])", NF),
    ("ss-K-nan", "StateSpace(A2, B2, C2, K=[NAN, 1.0])", NF),
    ("ss-A-nonsquare", "StateSpace(np.ones((2, 3)), B2, C2)", SH),
    ("ss-A-empty", "StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)))", SH),
    ("ss-A-3d", "StateSpace(np.ones((2, 2, 2)), B2, C2)", SH),
    ("ss-A-ragged", "StateSpace([[1.0, 2.0], [3.0]], B2, C2)", SH),
    ("ss-B-rows", "StateSpace(A2, [[1.0], [2.0], [3.0]], C2)", SH),
    ("ss-C-cols", "StateSpace(A2, B2, [[1.0, 2.0, 3.0]])", SH),
    ("ss-D-shape", "StateSpace(A2, B2, C2, np.zeros((2, 2)))", SH),
    ("ss-K-shape", "StateSpace(A2, B2, C2, K=np.ones((3, 1)))", SH),
    ("ss-A-complex", "StateSpace([[1j]], [[1.0]], [[1.0]])", IP),
    ("ss-A-str", "StateSpace(STR, [[1.0]], [[1.0]])", WRONGTYPE),
    ("ss-A-None", "StateSpace(None, [[1.0]], [[1.0]])", WRONGTYPE),
    ("ss-B-None", "StateSpace(A2, None, C2)", WRONGTYPE),
    ("ss-to_discrete-Ts0", "StateSpace(A2, B2, C2).to_discrete(0.0)", IP),
    ("ss-to_discrete-Tsneg", "StateSpace(A2, B2, C2).to_discrete(-0.1)", IP),
    ("ss-to_discrete-Tsnan", "StateSpace(A2, B2, C2).to_discrete(NAN)", NF),
    ("ss-to_discrete-Tsinf", "StateSpace(A2, B2, C2).to_discrete(INF)", NF),
    ("ss-to_discrete-TsNone", "StateSpace(A2, B2, C2).to_discrete(None)", IP),
    ("ss-to_discrete-Tsbool", "StateSpace(A2, B2, C2).to_discrete(True)", IP),
    ("ss-to_discrete-Tsstr", "StateSpace(A2, B2, C2).to_discrete('0.5')", IP),
    ("ss-to_discrete-Tscomplex", "StateSpace(A2, B2, C2).to_discrete(0.5 + 0j)", IP),
    ("ss-to_discrete-form", "StateSpace(A2, B2, C2).to_discrete(0.5, form='gamma')", IP),
    ("ss-freqresp-nan", "StateSpace(A2, B2, C2).freqresp([1.0, NAN])", NF),
    ("ss-freqresp-2d", "StateSpace(A2, B2, C2).freqresp(np.ones((2, 2)))", SH),
    ("ss-freqresp-complex", "StateSpace(A2, B2, C2).freqresp([1j])", IP),
    ("ss-freqresp-str", "StateSpace(A2, B2, C2).freqresp(STR)", WRONGTYPE),
    ("ss-zeros-nonsquare", "StateSpace(A2, np.eye(2), C2).zeros()", SH),
    ("ss-is_stable-tol-neg", "StateSpace(A2, B2, C2).is_stable(tol=-1.0)", IP),
    ("ss-is_stable-tol-nan", "StateSpace(A2, B2, C2).is_stable(tol=NAN)", (IP, NF)),
    ("ss-freqresp-at-pole", "StateSpace([[0.0]], [[1.0]], [[1.0]]).freqresp([0.0])",
     SING, FIN),
    # DiscreteStateSpace
    ("dss-Ts0", "DiscreteStateSpace(F2, G2, H2, Ts=0.0)", IP),
    ("dss-Tsneg", "DiscreteStateSpace(F2, G2, H2, Ts=-1.0)", IP),
    ("dss-Tsnan", "DiscreteStateSpace(F2, G2, H2, Ts=NAN)", NF),
    ("dss-Tsinf", "DiscreteStateSpace(F2, G2, H2, Ts=INF)", NF),
    ("dss-TsNone", "DiscreteStateSpace(F2, G2, H2, Ts=None)", IP),
    ("dss-Tsbool", "DiscreteStateSpace(F2, G2, H2, Ts=True)", IP),
    ("dss-Tsstr", "DiscreteStateSpace(F2, G2, H2, Ts='1')", IP),
    ("dss-form", "DiscreteStateSpace(F2, G2, H2, Ts=1.0, form='z')", IP),
    ("dss-form-None", "DiscreteStateSpace(F2, G2, H2, Ts=1.0, form=None)", IP),
    ("dss-F-nan", "DiscreteStateSpace([[NAN, 0], [0, 1]], G2, H2, Ts=1.0)", NF),
    ("dss-G-inf", "DiscreteStateSpace(F2, [[INF], [0]], H2, Ts=1.0)", NF),
    ("dss-H-shape", "DiscreteStateSpace(F2, G2, [[1.0, 2.0, 3.0]], Ts=1.0)", SH),
    ("dss-empty", "DiscreteStateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), Ts=1.0)", SH),
    ("dss-to_form-bad", "DiscreteStateSpace(F2, G2, H2, Ts=1.0).to_form('continuous')", IP),
    ("dss-freqresp-inf", "DiscreteStateSpace(F2, G2, H2, Ts=1.0).freqresp([INF])", NF),
    ("dss-innovation-noK", "DiscreteStateSpace(F2, G2, H2, Ts=1.0).innovation_model()", IP),
    ("dss-to_delta-overflow-Ts",
     "DiscreteStateSpace(F2, G2, H2, Ts=1e-320).to_delta()", TYPED, FIN),
    # ARMAX
    ("armax-b-empty", "ARMAX([0.5], [])", SH),
    ("armax-a-nan", "ARMAX([NAN], [1.0])", NF),
    ("armax-b-inf", "ARMAX([0.5], [INF])", NF),
    ("armax-c-nan", "ARMAX([0.5], [1.0], [NAN])", NF),
    ("armax-a-2d", "ARMAX([[0.5, 0.1]], [1.0])", SH),
    ("armax-a-complex", "ARMAX([0.5j], [1.0])", IP),
    ("armax-a-str", "ARMAX(STR, [1.0])", WRONGTYPE),
    ("armax-b-None", "ARMAX([0.5], None)", WRONGTYPE),
    ("armax-sigma2-neg", "ARMAX([0.5], [1.0], sigma2=-0.1)", IP),
    ("armax-sigma2-nan", "ARMAX([0.5], [1.0], sigma2=NAN)", NF),
    ("armax-sigma2-str", "ARMAX([0.5], [1.0], sigma2='0.1')", IP),
    ("armax-Ts0", "ARMAX([0.5], [1.0], Ts=0)", IP),
    ("armax-Tsneg", "ARMAX([0.5], [1.0], Ts=-0.5)", IP),
    ("armax-Tsnan", "ARMAX([0.5], [1.0], Ts=NAN)", NF),
    ("armax-Tsbool", "ARMAX([0.5], [1.0], Ts=True)", IP),
    ("armax-Tsstr", "ARMAX([0.5], [1.0], Ts='0.5')", IP),
    ("armax-from_poly-A0", "ARMAX.from_polynomials([2.0, 0.5], [0.0, 1.0])", IP),
    ("armax-from_poly-B0", "ARMAX.from_polynomials([1.0, 0.5], [1.0, 1.0])", IP),
    ("armax-from_poly-C0", "ARMAX.from_polynomials([1.0, 0.5], [0.0, 1.0], [0.5])", IP),
    ("armax-from_poly-empty", "ARMAX.from_polynomials([], [0.0, 1.0])", SH),
    ("armax-from_cont-improper", "ARMAX.from_continuous([1, 1], [1, 2], Ts=0.5)", IP),
    ("armax-from_cont-den0", "ARMAX.from_continuous([1], [0, 0], Ts=0.5)", IP),
    ("armax-from_cont-Ts0", "ARMAX.from_continuous([1], [1, 1], Ts=0.0)", IP),
    ("armax-from_cont-num-nan", "ARMAX.from_continuous([NAN], [1, 1], Ts=0.5)", NF),
    ("armax-from_cont-overflow", "ARMAX.from_continuous([1], [1, -1000], Ts=10.0)", TYPED, FIN),
    ("armax-polynomials-float", "P3.polynomials(n=3.5)", IP),
    ("armax-polynomials-small", "P3.polynomials(n=1)", IP),
    ("armax-polynomials-huge", "P3.polynomials(n=10**15)", (IP, "MemoryError")),
    ("armax-innovation-noTs", "P3n.innovation_form()", IP),
    ("armax-delta-noTs", "P3n.delta_parameters()", IP),
    ("armax-freqresp-noTs", "P3n.freqresp([1.0])", IP),
    ("armax-freqresp-nan", "P3.freqresp([NAN])", NF),
    ("armax-is_min_phase-tol", "P3.is_minimum_phase(tol='x')", IP),
    ("armax-b-zero-zeros", "ARMAX([0.5], [0.0], Ts=1.0).zeros()", None, FIN),
    # shift_to_delta / delta_to_shift / zoh
    ("s2d-TsNone", "shift_to_delta([0.5], [1.0])", IP),
    ("s2d-Ts0", "shift_to_delta([0.5], [1.0], Ts=0.0)", IP),
    ("s2d-Tsnan", "shift_to_delta([0.5], [1.0], Ts=NAN)", NF),
    ("s2d-a-nan", "shift_to_delta([NAN], [1.0], Ts=0.5)", NF),
    ("s2d-b-empty", "shift_to_delta([0.5], [], Ts=0.5)", SH),
    ("s2d-a-2d", "shift_to_delta([[0.5]], [1.0], Ts=0.5)", SH),
    ("s2d-c-str", "shift_to_delta([0.5], [1.0], STR, Ts=0.5)", WRONGTYPE),
    ("s2d-tiny-Ts-overflow", "shift_to_delta([-1.5, 0.7], [1.0, 0.5], Ts=1e-200)", TYPED, FIN),
    ("d2s-TsNone", "delta_to_shift([0.5], [1.0])", IP),
    ("d2s-Tsneg", "delta_to_shift([0.5], [1.0], Ts=-1.0)", IP),
    ("d2s-alpha-empty", "delta_to_shift([], [], Ts=0.5)", SH),
    ("d2s-len-mismatch", "delta_to_shift([0.5, 0.1], [1.0], Ts=0.5)", SH),
    ("d2s-gamma-len", "delta_to_shift([0.5], [1.0], [0.1, 0.2], Ts=0.5)", SH),
    ("d2s-beta-inf", "delta_to_shift([0.5], [INF], Ts=0.5)", NF),
    ("zoh-Ts0", "zoh(A2, B2, 0.0)", IP),
    ("zoh-Tsneg", "zoh(A2, B2, -0.5)", IP),
    ("zoh-Tsnan", "zoh(A2, B2, NAN)", NF),
    ("zoh-TsNone", "zoh(A2, B2, None)", IP),
    ("zoh-A-nan", "zoh([[NAN]], [[1.0]], 0.5)", NF),
    ("zoh-A-nonsquare", "zoh(np.ones((2, 3)), B2, 0.5)", SH),
    ("zoh-B-rows", "zoh(A2, np.ones((3, 1)), 0.5)", SH),
    ("zoh-A-empty", "zoh(np.zeros((0, 0)), np.zeros((0, 1)), 0.5)", SH),
    ("zoh-overflow", "zoh([[1.0]], [[1.0]], 1e5)", TYPED, FIN),
]

# ============================================================================
# riccati
# ============================================================================

_R1 = "np.array([[1.0]])"
RICCATI = []
for _fn in ("dare", "care"):
    RICCATI += [
        # NaN/inf in every argument, list path and ndarray (direct-to-Rust) path
        (f"{_fn}-a-nan-list", f"{_fn}([[NAN]], [[1.0]], [[1.0]], [[1.0]])", NF),
        (f"{_fn}-a-nan-arr", f"{_fn}(np.array([[NAN]]), {_R1}, {_R1}, {_R1})", NF),
        (f"{_fn}-b-inf-arr", f"{_fn}({_R1}, np.array([[INF]]), {_R1}, {_R1})", NF),
        (f"{_fn}-q-nan-arr", f"{_fn}({_R1}, {_R1}, np.array([[NAN]]), {_R1})", NF),
        (f"{_fn}-r-nan-arr", f"{_fn}({_R1}, {_R1}, {_R1}, np.array([[NAN]]))", NF),
        (f"{_fn}-x0-nan-arr", f"{_fn}({_R1}, {_R1}, {_R1}, {_R1}, x0=np.array([[NAN]]))", NF),
        (f"{_fn}-a-nonsquare-arr", f"{_fn}(np.ones((2, 3)), np.ones((2, 1)), np.eye(2), {_R1})", SH),
        (f"{_fn}-a-empty-arr", f"{_fn}(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), {_R1})", SH),
        (f"{_fn}-b-zero-cols-arr", f"{_fn}(F2, np.zeros((2, 0)), I2, np.zeros((0, 0)))", SH),
        (f"{_fn}-b-rows-arr", f"{_fn}(F2, np.ones((3, 1)), I2, {_R1})", SH),
        (f"{_fn}-q-shape-arr", f"{_fn}(F2, G2, np.eye(3), {_R1})", SH),
        (f"{_fn}-r-shape-arr", f"{_fn}(F2, G2, I2, np.eye(2))", SH),
        (f"{_fn}-x0-shape-arr", f"{_fn}(F2, G2, I2, {_R1}, x0=np.eye(3))", SH),
        (f"{_fn}-a-3d", f"{_fn}(np.ones((1, 1, 1)), [[1.0]], [[1.0]], [[1.0]])", SH),
        (f"{_fn}-a-1d", f"{_fn}(np.ones(2), G2, I2, [[1.0]])", SH),
        (f"{_fn}-a-complex", f"{_fn}([[1j]], [[1.0]], [[1.0]], [[1.0]])", IP),
        (f"{_fn}-a-complex-arr", f"{_fn}(np.array([[1.0 + 0j]]), {_R1}, {_R1}, {_R1})", IP),
        (f"{_fn}-a-str", f"{_fn}(STR, [[1.0]], [[1.0]], [[1.0]])", WRONGTYPE),
        (f"{_fn}-a-None", f"{_fn}(None, [[1.0]], [[1.0]], [[1.0]])", WRONGTYPE),
        (f"{_fn}-r-None", f"{_fn}([[1.0]], [[1.0]], [[1.0]], None)", WRONGTYPE),
        (f"{_fn}-a-ragged", f"{_fn}([[1.0, 2.0], [1.0]], G2, I2, [[1.0]])", (SH, IP)),
        # R = 0: the DARE's cheap-control limit is solvable (R + BᵀXB > 0), the CARE's is not
        (f"{_fn}-r-zero", f"{_fn}({_R1}, {_R1}, {_R1}, np.array([[0.0]]))",
         *((IP,) if _fn == "care" else ("LqgltrError", dict(finite_ok=True)))),
        (f"{_fn}-r-neg", f"{_fn}({_R1}, {_R1}, {_R1}, np.array([[-1.0]]))", IP),
        (f"{_fn}-r-neg-list", f"{_fn}([[1.0]], [[1.0]], [[1.0]], -1.0)", IP),
        (f"{_fn}-r-indef-2x2", f"{_fn}(F2, np.eye(2), I2, np.diag([1.0, -1.0]))", IP),
        (f"{_fn}-q-asym", f"{_fn}(F2, G2, np.array([[1.0, 1.0], [0.0, 1.0]]), {_R1})", IP),
        (f"{_fn}-r-asym", f"{_fn}(F2, np.eye(2), I2, np.array([[1.0, 0.5], [0.0, 1.0]]))", IP),
        (f"{_fn}-method-bad", f"{_fn}({_R1}, {_R1}, {_R1}, {_R1}, method='slycot')", IP),
        (f"{_fn}-method-None", f"{_fn}({_R1}, {_R1}, {_R1}, {_R1}, method=None)", IP),
        (f"{_fn}-x0-with-scipy", f"{_fn}({_R1}, {_R1}, {_R1}, {_R1}, method='scipy', x0={_R1})", IP),
        (f"{_fn}-scipy-nan", f"{_fn}([[NAN]], [[1.0]], [[1.0]], [[1.0]], method='scipy')", NF),
        (f"{_fn}-huge-arr", f"{_fn}(np.array([[1e200]]), {_R1}, {_R1}, {_R1})", TYPED, FIN),
        (f"{_fn}-huge-q", f"{_fn}({_R1}, {_R1}, np.array([[1e308]]), {_R1})", TYPED, FIN),
        (f"{_fn}-tiny-r", f"{_fn}({_R1}, {_R1}, {_R1}, np.array([[1e-320]]))", TYPED, FIN),
    ]
RICCATI += [
    # no stabilising solution
    ("dare-unstabilisable", "dare(np.array([[2.0]]), np.array([[0.0]]), np.array([[1.0]]), np.array([[1.0]]))", NOSTAB),
    ("dare-unit-circle-unobs", "dare(np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]]), np.array([[1.0]]))", NOSTAB),
    ("dare-unit-circle-unobs-list", "dare([[-1.0]], [[1.0]], [[0.0]], [[1.0]])", NOSTAB),
    ("dare-unstab-2x2", "dare(np.diag([2.0, 0.5]), np.array([[0.0], [1.0]]), I2, np.array([[1.0]]))", NOSTAB),
    ("care-unstabilisable", "care(np.array([[1.0]]), np.array([[0.0]]), np.array([[1.0]]), np.array([[1.0]]))", NOSTAB),
    ("care-imag-axis-unobs", "care(np.array([[0.0]]), np.array([[1.0]]), np.array([[0.0]]), np.array([[1.0]]))", NOSTAB),
    ("care-oscillator-unobs", "care(np.array([[0.0, 1.0], [-1.0, 0.0]]), B2, np.zeros((2, 2)), np.array([[1.0]]))", NOSTAB),
    ("dare-scipy-unstab", "dare([[2.0]], [[0.0]], [[1.0]], [[1.0]], method='scipy')", NOSTAB),
    # unusual but legal layouts: must equal the plain C-contiguous solve
    ("dare-fortran-order", """
        a = np.array([[0.9, 0.3], [0.1, 0.8]]); b = np.array([[1.0, 0.0], [0.5, 1.0]])
        q = np.array([[2.0, 0.3], [0.3, 1.0]]); r = np.array([[1.0, 0.2], [0.2, 3.0]])
        x = dare(np.asfortranarray(a), np.asfortranarray(b), np.asfortranarray(q), np.asfortranarray(r))
        import scipy.linalg
        assert np.allclose(x, scipy.linalg.solve_discrete_are(a, b, q, r), rtol=1e-9), x
        return x
        """, None, FIN),
    ("dare-strided-view", """
        big = np.zeros((4, 4)); big[::2, ::2] = [[0.9, 0.3], [0.1, 0.8]]
        a = big[::2, ::2]; b = np.array([[1.0], [0.5]]); q = np.eye(2); r = np.array([[1.0]])
        x = dare(a, b, q, r)
        import scipy.linalg
        assert np.allclose(x, scipy.linalg.solve_discrete_are(np.ascontiguousarray(a), b, q, r), rtol=1e-9), x
        return x
        """, None, FIN),
    ("care-transposed-view", """
        a = np.array([[0.0, -2.0], [1.0, -3.0]]).T; b = np.array([[0.0, 1.0]]).T
        x = care(a, b, np.eye(2), np.array([[1.0]]))
        import scipy.linalg
        assert np.allclose(x, scipy.linalg.solve_continuous_are(np.ascontiguousarray(a), np.ascontiguousarray(b), np.eye(2), [[1.0]]), rtol=1e-9), x
        return x
        """, None, FIN),
    ("dare-float32", "dare(np.array([[0.5]], dtype=np.float32), [[1.0]], [[1.0]], [[1.0]])", None, FIN),
    ("dare-int", "dare([[2]], [[1]], [[1]], [[1]])", None, FIN),
    # kalman_gains
    ("kg-F-nan", "kalman_gains([[NAN]], [[1.0]], [[1.0]], [[1.0]])", NF),
    ("kg-H-inf", "kalman_gains(F2, [[1.0, INF]], I2, [[1.0]])", NF),
    ("kg-Sw-nan", "kalman_gains(F2, H2, [[NAN, 0], [0, 1]], [[1.0]])", NF),
    ("kg-Sv-nan", "kalman_gains(F2, H2, I2, [[NAN]])", NF),
    ("kg-F-nonsquare", "kalman_gains(np.ones((2, 3)), H2, I2, [[1.0]])", SH),
    ("kg-H-cols", "kalman_gains(F2, [[1.0, 0.0, 0.0]], I2, [[1.0]])", SH),
    ("kg-Sw-shape", "kalman_gains(F2, H2, np.eye(3), [[1.0]])", SH),
    ("kg-Sv-shape", "kalman_gains(F2, H2, I2, np.eye(2))", SH),
    ("kg-F-empty", "kalman_gains(np.zeros((0, 0)), np.zeros((1, 0)), np.zeros((0, 0)), [[1.0]])", SH),
    ("kg-F-3d", "kalman_gains(np.ones((2, 2, 2)), H2, I2, [[1.0]])", SH),
    # Sv = 0 (noise-free measurement) is a singular-R DARE: solvable when HPHᵀ > 0
    ("kg-Sv-zero", "kalman_gains(F2, H2, I2, [[0.0]])", "LqgltrError", dict(finite_ok=True)),
    ("kg-Sv-neg", "kalman_gains(F2, H2, I2, -1.0)", IP),
    ("kg-Sw-asym", "kalman_gains(F2, H2, [[1.0, 0.5], [0.0, 1.0]], [[1.0]])", IP),
    ("kg-not-detectable", "kalman_gains([[2.0]], [[0.0]], [[1.0]], [[1.0]])", NOSTAB),
    ("kg-Ts0", "kalman_gains(F2, H2, I2, [[1.0]], Ts=0.0)", IP),
    ("kg-Tsneg", "kalman_gains(F2, H2, I2, [[1.0]], Ts=-0.5)", IP),
    ("kg-Tsnan", "kalman_gains(F2, H2, I2, [[1.0]], Ts=NAN)", (IP, NF)),
    ("kg-Tsstr", "kalman_gains(F2, H2, I2, [[1.0]], Ts='0.5')", IP),
    ("kg-Tsbool", "kalman_gains(F2, H2, I2, [[1.0]], Ts=True)", IP),
    ("kg-Tscomplex", "kalman_gains(F2, H2, I2, [[1.0]], Ts=0.5j)", IP),
    ("kg-F-complex", "kalman_gains([[0.5j]], [[1.0]], [[1.0]], [[1.0]])", IP),
    ("kg-F-None", "kalman_gains(None, [[1.0]], [[1.0]], [[1.0]])", WRONGTYPE),
    ("kg-F-str", "kalman_gains(STR, [[1.0]], [[1.0]], [[1.0]])", WRONGTYPE),
    ("kg-singular-F-legal", "kalman_gains(np.zeros((2, 2)), H2, I2, [[1.0]])", None, FIN),
]

# ============================================================================
# estimation
# ============================================================================

_y = "np.sin(np.arange(50.0))"
_u = "np.cos(np.arange(50.0) * 0.7)"
ESTIMATION = [
    ("est-na0", "Estimator(0, 1)", IP),
    ("est-nb0", "Estimator(1, 0)", IP),
    ("est-na-neg", "Estimator(-1, 1)", IP),
    ("est-na-float", "Estimator(1.5, 1)", IP),
    ("est-na-str", "Estimator('2', 1)", IP),
    ("est-na-bool", "Estimator(True, 1)", IP),
    ("est-na-None", "Estimator(None, 1)", IP),
    ("est-nc-neg", "Estimator(1, 1, -1, method='rplr')", IP),
    ("est-nc-rls", "Estimator(1, 1, 1, method='rls')", IP),
    ("est-method", "Estimator(1, 1, method='ols')", IP),
    ("est-method-None", "Estimator(1, 1, method=None)", IP),
    ("est-form", "Estimator(1, 1, form='gamma')", IP),
    ("est-delta-noTs", "Estimator(1, 1, form='delta')", IP),
    ("est-Ts0", "Estimator(1, 1, form='delta', Ts=0.0)", IP),
    ("est-Tsneg", "Estimator(1, 1, form='delta', Ts=-0.5)", IP),
    ("est-Tsnan", "Estimator(1, 1, form='delta', Ts=NAN)", NF),
    ("est-Tsstr", "Estimator(1, 1, form='delta', Ts='0.5')", IP),
    ("est-Tsbool", "Estimator(1, 1, form='delta', Ts=True)", IP),
    ("est-forget0", "Estimator(1, 1, forgetting=0.0)", IP),
    ("est-forget-neg", "Estimator(1, 1, forgetting=-0.5)", IP),
    ("est-forget-gt1", "Estimator(1, 1, forgetting=1.01)", IP),
    ("est-forget-nan", "Estimator(1, 1, forgetting=NAN)", NF),
    ("est-forget-bool", "Estimator(1, 1, forgetting=True)", IP),
    ("est-P0-0", "Estimator(1, 1, P0=0.0)", IP),
    ("est-P0-neg", "Estimator(1, 1, P0=-1.0)", IP),
    ("est-P0-nan", "Estimator(1, 1, P0=NAN)", NF),
    ("est-P0-inf", "Estimator(1, 1, P0=INF)", NF),
    ("est-P0-complex", "Estimator(1, 1, P0=1j)", IP),
    ("est-P0-str", "Estimator(1, 1, P0='100')", IP),
    ("est-P0-shape", "Estimator(1, 1, P0=np.eye(3))", SH),
    ("est-P0-mat-nan", "Estimator(1, 1, P0=[[1.0, 0.0], [0.0, NAN]])", NF),
    ("est-P0-mat-indef", "Estimator(1, 1, P0=[[1.0, 0.0], [0.0, -1.0]])", IP),
    ("est-P0-mat-zero", "Estimator(1, 1, P0=np.zeros((2, 2)))", IP),
    ("est-P0-mat-asym", "Estimator(1, 1, P0=[[1.0, 0.5], [0.0, 1.0]])", IP),
    ("est-P0-mat-complex", "Estimator(1, 1, P0=np.eye(2) * (1 + 1j))", IP),
    ("est-P0-1d", "Estimator(1, 1, P0=[1.0, 1.0])", SH),
    ("est-theta0-len", "Estimator(1, 1, theta0=[0.0])", SH),
    ("est-theta0-nan", "Estimator(1, 1, theta0=[0.0, NAN])", NF),
    ("est-theta0-complex", "Estimator(1, 1, theta0=np.array([0.0, 1j]))", IP),
    ("est-theta0-str", "Estimator(1, 1, theta0=['a', 'b'])", WRONGTYPE),
    ("est-max_trace0", "Estimator(1, 1, max_trace=0.0)", IP),
    ("est-max_trace-nan", "Estimator(1, 1, max_trace=NAN)", NF),
    ("est-huge-order", "Estimator(10**9, 10**9)", (IP, "MemoryError"), {"timeout": 60}),
    ("est-huge-order-2", "Estimator(2**40, 1)", (IP, "MemoryError"), {"timeout": 60}),
    ("est-update-str", "Estimator(1, 1).update('a', 1.0)", IP),
    ("est-update-None", "Estimator(1, 1).update(None, 1.0)", IP),
    ("est-update-array", "Estimator(1, 1).update(np.array([1.0, 2.0]), 1.0)", (SH, IP)),
    ("est-update-complex", "Estimator(1, 1).update(1j, 1.0)", IP),
    ("est-update-nan-counted", """
        e = Estimator(1, 1)
        e.update(1.0, 0.5)
        th = e.theta.copy()
        r = e.update(NAN, 1.0)
        assert math.isnan(r) and e.n_skipped == 1 and np.array_equal(e.theta, th)
        return e.theta
        """, None, FIN),
    ("est-set_theta-len", "Estimator(1, 1).set_theta(np.zeros(3))", SH),
    ("est-set_theta-nan", "Estimator(1, 1).set_theta(np.array([0.0, NAN]))", NF),
    ("est-set_theta-list", "Estimator(1, 1).set_theta([0.1, 0.2])", None, FIN),
    # estimate
    ("estimate-y-nan", f"estimate(np.r_[{_y}[:-1], NAN], {_u}, 2, 2)", NF),
    ("estimate-u-inf", f"estimate({_y}, np.r_[INF, {_u}[1:]], 2, 2)", NF),
    ("estimate-y-2d", f"estimate({_y}.reshape(5, 10), {_u}.reshape(5, 10), 2, 2)", SH),
    ("estimate-y-0d", "estimate(1.0, 1.0, 1, 1)", SH),
    ("estimate-len-mismatch", f"estimate({_y}, {_u}[:-1], 2, 2)", SH),
    ("estimate-y-str", f"estimate(['a'] * 50, {_u}, 2, 2)", WRONGTYPE),
    ("estimate-y-None", f"estimate(None, {_u}, 2, 2)", WRONGTYPE),
    ("estimate-y-complex", f"estimate({_y} + 1j, {_u}, 2, 2)", IP),
    ("estimate-y-complex-list", f"estimate([1j] * 50, {_u}, 2, 2)", IP),
    ("estimate-y-ragged", "estimate([[1.0], [1.0, 2.0]], [1.0, 2.0], 1, 1)", (SH, IP)),
    ("estimate-na0", f"estimate({_y}, {_u}, 0, 2)", IP),
    ("estimate-forget-gt1", f"estimate({_y}, {_u}, 2, 2, forgetting=2.0)", IP),
    ("estimate-P0-neg", f"estimate({_y}, {_u}, 2, 2, P0=-5)", IP),
    ("estimate-P0-indef", f"estimate({_y}, {_u}, 1, 1, P0=-np.eye(2))", IP),
    ("estimate-delta-Ts0", f"estimate({_y}, {_u}, 2, 2, form='delta', Ts=0)", IP),
    ("estimate-rpem-nc-ok", f"estimate({_y}, {_u}, 2, 2, 1, method='rpem')", None, FIN),
    ("estimate-empty", "estimate(np.zeros(0), np.zeros(0), 2, 2)", SH, FIN),
    ("estimate-huge-order", f"estimate({_y}, {_u}, 10**9, 10**9)", (IP, "MemoryError")),
    ("estimate-order-longer-than-data", "estimate(np.ones(3), np.ones(3), 5, 5)", IP, FIN),
    ("estimate-delta-tiny-Ts", f"estimate({_y}, {_u}, 2, 2, form='delta', Ts=1e-200)", TYPED, FIN),
    ("estimate-huge-data", f"estimate({_y} * 1e300, {_u} * 1e300, 2, 2)", TYPED, FIN),
]

# ============================================================================
# ltr
# ============================================================================

_Kf = "np.array([[0.5], [0.1]])"
_Kc = "np.array([[-0.5, -1.0]])"
LTR = [
    # ltr_gain
    ("ltr-G-zero", "ltr_gain(F2, np.zeros((2, 1)), H2)", SING),
    ("ltr-HG-zero", "ltr_gain(F2, G2, H2)", SING),
    ("ltr-G-denormal", "ltr_gain([[0.5]], [[1e-320]], [[1.0]])", SING, FIN),
    ("ltr-G-tiny", "ltr_gain([[0.5]], [[1e-300]], [[1e-300]])", (SING,), FIN),
    ("ltr-F-nan", "ltr_gain([[NAN, 0], [0, 1]], [[1.0], [0.0]], H2)", NF),
    ("ltr-G-inf", "ltr_gain(F2, [[INF], [1.0]], H2)", NF),
    ("ltr-H-nan", "ltr_gain(F2, [[1.0], [1.0]], [[NAN, 0.0]])", NF),
    ("ltr-nonsquare", "ltr_gain(F2, np.eye(2), H2)", SH),
    ("ltr-F-nonsquare", "ltr_gain(np.ones((2, 3)), G2, H2)", SH),
    ("ltr-F-empty", "ltr_gain(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)))", SH),
    ("ltr-F-3d", "ltr_gain(np.ones((1, 1, 1)), [[1.0]], [[1.0]])", SH),
    ("ltr-G-rows", "ltr_gain(F2, np.ones((3, 1)), H2)", SH),
    ("ltr-form-cont", "ltr_gain(A2, B2, C2, form='continuous')", IP),
    ("ltr-form-bad", "ltr_gain(F2, [[1.0], [1.0]], H2, form='z')", IP),
    ("ltr-delta-noTs", "ltr_gain(F2, [[1.0], [1.0]], H2, form='delta')", IP),
    ("ltr-delta-Ts0", "ltr_gain(F2, [[1.0], [1.0]], H2, form='delta', Ts=0.0)", IP),
    ("ltr-delta-Tsneg", "ltr_gain(F2, [[1.0], [1.0]], H2, form='delta', Ts=-0.1)", IP),
    ("ltr-delta-Tsnan", "ltr_gain(F2, [[1.0], [1.0]], H2, form='delta', Ts=NAN)", NF),
    ("ltr-shift-Tsneg", "ltr_gain(F2, [[1.0], [1.0]], H2, Ts=-1.0)", IP),
    ("ltr-F-complex", "ltr_gain([[0.5j]], [[1.0]], [[1.0]])", IP),
    ("ltr-F-None", "ltr_gain(None, [[1.0]], [[1.0]])", WRONGTYPE),
    ("ltr-F-str", "ltr_gain(STR, [[1.0]], [[1.0]])", WRONGTYPE),
    ("ltr-delta-tinyTs", "ltr_gain(F2, [[1.0], [1.0]], H2, form='delta', Ts=1e-320)", TYPED, FIN),
    # lq_gain
    ("lq-rho0", "lq_gain(F2, G2, H2, 0.0, Ts=1.0)", IP),
    ("lq-rho-neg", "lq_gain(F2, G2, H2, -1.0, Ts=1.0)", IP),
    ("lq-rho-nan", "lq_gain(F2, G2, H2, NAN, Ts=1.0)", NF),
    ("lq-rho-inf", "lq_gain(F2, G2, H2, INF, Ts=1.0)", NF),
    ("lq-rho-str", "lq_gain(F2, G2, H2, '0.1', Ts=1.0)", IP),
    ("lq-rho-None", "lq_gain(F2, G2, H2, None, Ts=1.0)", IP),
    ("lq-rho-bool", "lq_gain(F2, G2, H2, True, Ts=1.0)", IP),
    ("lq-rho-complex", "lq_gain(F2, G2, H2, 0.1j, Ts=1.0)", IP),
    ("lq-rho-array", "lq_gain(F2, G2, H2, np.array([0.1, 0.2]), Ts=1.0)", (IP, SH)),
    ("lq-Q-asym", "lq_gain(F2, G2, H2, 0.1, Q=[[1.0, 1.0], [0.0, 1.0]], Ts=1.0)", IP),
    ("lq-Q-shape", "lq_gain(F2, G2, H2, 0.1, Q=np.eye(3), Ts=1.0)", SH),
    ("lq-Q-nan", "lq_gain(F2, G2, H2, 0.1, Q=[[NAN, 0], [0, 1]], Ts=1.0)", NF),
    ("lq-unstabilisable", "lq_gain([[2.0]], [[0.0]], [[1.0]], 0.1, Ts=1.0)", NOSTAB),
    ("lq-unstab-delta", "lq_gain([[2.0]], [[0.0]], [[1.0]], 0.1, form='delta', Ts=0.5)", NOSTAB),
    ("lq-unstab-cont", "lq_gain([[1.0]], [[0.0]], [[1.0]], 0.1, form='continuous')", NOSTAB),
    ("lq-unobs-unit-circle", "lq_gain([[1.0]], [[1.0]], [[0.0]], 0.1, Ts=1.0)", NOSTAB),
    ("lq-form-bad", "lq_gain(F2, G2, H2, 0.1, form='s')", IP),
    ("lq-delta-noTs", "lq_gain(F2, G2, H2, 0.1, form='delta')", IP),
    ("lq-F-nan", "lq_gain([[NAN]], [[1.0]], [[1.0]], 0.1, Ts=1.0)", NF),
    ("lq-G-shape", "lq_gain(F2, np.ones((3, 1)), H2, 0.1, Ts=1.0)", SH),
    ("lq-tiny-rho", "lq_gain(F2, G2, H2, 1e-320, Ts=1.0)", TYPED, FIN),
    ("lq-huge-rho", "lq_gain(F2, G2, H2, 1e308, Ts=1.0)", TYPED, FIN),
    ("lq-shift-noTs-legal", "lq_gain(F2, G2, H2, 0.1)", None, FIN),  # docstring: Ts required for delta only
    ("lq-nonsquare-legal", "lq_gain(F2, np.eye(2), H2, 0.1, Ts=1.0)", None, FIN),
    # discrete_filter_gains
    ("dfg-Sv-zero", "discrete_filter_gains(F2, H2, I2, [[0.0]])", "LqgltrError", dict(finite_ok=True)),  # singular-R DARE
    ("dfg-Sv-neg", "discrete_filter_gains(F2, H2, I2, [[-1.0]])", IP),
    ("dfg-Sw-nan", "discrete_filter_gains(F2, H2, [[NAN, 0], [0, 1]], [[1.0]])", NF),
    ("dfg-Sw-asym", "discrete_filter_gains(F2, H2, [[1.0, 0.3], [0.0, 1.0]], [[1.0]])", IP),
    ("dfg-Sw-shape", "discrete_filter_gains(F2, H2, np.eye(3), [[1.0]])", SH),
    ("dfg-Sv-shape", "discrete_filter_gains(F2, H2, I2, np.eye(2))", SH),
    ("dfg-Sv-scalar", "discrete_filter_gains(F2, H2, I2, 1.0)", SH, FIN),
    ("dfg-form-cont", "discrete_filter_gains(F2, H2, I2, [[1.0]], form='continuous')", IP),
    ("dfg-delta-noTs", "discrete_filter_gains(F2, H2, I2, [[1.0]], form='delta')", IP),
    ("dfg-delta-Ts0", "discrete_filter_gains(F2, H2, I2, [[1.0]], form='delta', Ts=0)", IP),
    ("dfg-not-detectable", "discrete_filter_gains([[2.0]], [[0.0]], [[1.0]], [[1.0]])", NOSTAB),
    ("dfg-F-str", "discrete_filter_gains(STR, H2, I2, [[1.0]])", WRONGTYPE),
    # continuous_filter_gain
    ("cfg-mu0", "continuous_filter_gain(A2, C2, I2, mu=0.0)", IP),
    ("cfg-mu-neg", "continuous_filter_gain(A2, C2, I2, mu=-1.0)", IP),
    ("cfg-mu-nan", "continuous_filter_gain(A2, C2, I2, mu=NAN)", NF),
    ("cfg-mu-str", "continuous_filter_gain(A2, C2, I2, mu='1')", IP),
    ("cfg-W-shape", "continuous_filter_gain(A2, C2, np.eye(3))", SH),
    ("cfg-W-nan", "continuous_filter_gain(A2, C2, [[NAN, 0], [0, 1]])", NF),
    ("cfg-W-asym", "continuous_filter_gain(A2, C2, [[1.0, 1.0], [0.0, 1.0]])", IP),
    ("cfg-A-nan", "continuous_filter_gain([[NAN]], [[1.0]], [[1.0]])", NF),
    ("cfg-C-shape", "continuous_filter_gain(A2, [[1.0, 0.0, 0.0]], I2)", SH),
    ("cfg-not-detectable", "continuous_filter_gain([[1.0]], [[0.0]], [[1.0]])", NOSTAB),
    # compensator
    ("comp-Kc-shape", f"compensator(F2, G2, H2, np.ones((1, 3)), {_Kf}, Ts=1.0)", SH),
    ("comp-Kf-shape", f"compensator(F2, G2, H2, {_Kc}, np.ones((3, 1)), Ts=1.0)", SH),
    ("comp-Kf-nan", f"compensator(F2, G2, H2, {_Kc}, [[NAN], [0.0]], Ts=1.0)", NF),
    ("comp-Kc-inf", f"compensator(F2, G2, H2, [[INF, 0.0]], {_Kf}, Ts=1.0)", NF),
    ("comp-controller-bad", f"compensator(F2, G2, H2, {_Kc}, {_Kf}, Ts=1.0, controller='kalman')", IP),
    ("comp-cont-predictor", f"compensator(A2, B2, C2, {_Kc}, {_Kf}, form='continuous', controller='predictor')", IP),
    ("comp-shift-noTs", f"compensator(F2, G2, H2, {_Kc}, {_Kf})", IP),
    ("comp-Ts0", f"compensator(F2, G2, H2, {_Kc}, {_Kf}, Ts=0.0)", IP),
    ("comp-Tsnan", f"compensator(F2, G2, H2, {_Kc}, {_Kf}, Ts=NAN)", NF),
    ("comp-form-bad", f"compensator(F2, G2, H2, {_Kc}, {_Kf}, form='w', Ts=1.0)", IP),
    ("comp-Kc-None", f"compensator(F2, G2, H2, None, {_Kf}, Ts=1.0)", WRONGTYPE),
    ("comp-Kc-complex", f"compensator(F2, G2, H2, [[1j, 0.0]], {_Kf}, Ts=1.0)", IP),
    # feedback_loop
    ("fb-plant-None", "feedback_loop(None, StateSpace(A2, B2, C2))", IP),
    ("fb-plant-armax", "feedback_loop(P3, P3.innovation_form())", IP),
    ("fb-mixed", "feedback_loop(StateSpace(A2, B2, C2), DiscreteStateSpace(F2, G2, H2, Ts=1.0))", IP),
    ("fb-Ts-differ", "feedback_loop(DiscreteStateSpace(F2, G2, H2, Ts=1.0), DiscreteStateSpace(F2, G2, H2, Ts=0.5))", IP),
    ("fb-dims", "feedback_loop(StateSpace(A2, B2, C2), StateSpace(A2, np.eye(2), np.eye(2)))", SH),
    ("fb-ill-posed", "feedback_loop(StateSpace([[-1.0]], [[1.0]], [[1.0]], [[1.0]]), StateSpace([[-1.0]], [[1.0]], [[1.0]], [[-1.0]]))", SING),
    ("fb-comp-str", "feedback_loop(StateSpace(A2, B2, C2), 'K')", IP),
    # recovery
    ("rec-omega-nan", f"recovery(F2, G2, H2, {_Kf}, [0.1, NAN], Ts=1.0)", NF),
    ("rec-omega-inf", f"recovery(F2, G2, H2, {_Kf}, [INF], Ts=1.0)", NF),
    ("rec-omega-empty", f"recovery(F2, G2, H2, {_Kf}, [], Ts=1.0)", SH),
    ("rec-omega-2d", f"recovery(F2, G2, H2, {_Kf}, np.ones((2, 2)), Ts=1.0)", SH),
    ("rec-omega-complex", f"recovery(F2, G2, H2, {_Kf}, [1j], Ts=1.0)", IP),
    ("rec-omega-str", f"recovery(F2, G2, H2, {_Kf}, STR, Ts=1.0)", WRONGTYPE),
    ("rec-omega-None", f"recovery(F2, G2, H2, {_Kf}, None, Ts=1.0)", WRONGTYPE),
    ("rec-rho-neg", f"recovery(F2, G2, H2, {_Kf}, [0.1], Ts=1.0, rho=-1.0)", IP),
    ("rec-rho-nan", f"recovery(F2, G2, H2, {_Kf}, [0.1], Ts=1.0, rho=NAN)", NF),
    ("rec-cont-rho0", f"recovery(A2, B2, C2, {_Kf}, [0.1], form='continuous')", IP),
    ("rec-cont-predictor", f"recovery(A2, B2, C2, {_Kf}, [0.1], form='continuous', rho=0.1, controller='predictor')", IP),
    ("rec-noTs", f"recovery(F2, G2, H2, {_Kf}, [0.1])", IP),
    ("rec-Ts0", f"recovery(F2, G2, H2, {_Kf}, [0.1], Ts=0.0)", IP),
    ("rec-Kf-shape", "recovery(F2, G2, H2, np.ones((3, 1)), [0.1], Ts=1.0)", SH),
    ("rec-Kf-nan", "recovery(F2, G2, H2, [[NAN], [0.0]], [0.1], Ts=1.0)", NF),
    ("rec-Kc-shape", f"recovery(F2, G2, H2, {_Kf}, [0.1], Ts=1.0, Kc=np.ones((2, 2)))", SH),
    ("rec-nonsquare", f"recovery(F2, np.eye(2), H2, {_Kf}, [0.1], Ts=1.0)", SH),
    ("rec-HG-zero", f"recovery(F2, np.zeros((2, 1)), H2, {_Kf}, [0.1], Ts=1.0)", SING),
    ("rec-at-pole-shift", "recovery([[1.0]], [[1.0]], [[1.0]], [[0.5]], [0.0], Ts=1.0)", SING, FIN),
    ("rec-at-pole-cont", "recovery([[0.0]], [[1.0]], [[1.0]], [[0.5]], [0.0], form='continuous', rho=0.1)", SING, FIN),
    ("rec-controller-bad", f"recovery(F2, G2, H2, {_Kf}, [0.1], Ts=1.0, controller=None)", IP),
    ("rec-unstab-rho", f"recovery([[2.0, 0.0], [0.0, 0.5]], [[0.0], [1.0]], [[1.0, 1.0]], {_Kf}, [0.1], Ts=1.0, rho=0.1)", NOSTAB),
    # recovery_for
    ("recfor-None", "recovery_for(None, [[0.5]], [0.1])", IP),
    ("recfor-str", "recovery_for('plant', [[0.5]], [0.1])", IP),
    ("recfor-armax-noTs", "recovery_for(P3n, np.ones((3, 1)), [0.1])", IP),
    ("recfor-armax-Kf-shape", "recovery_for(P3, np.ones((2, 1)), [0.1])", SH),
    ("recfor-omega-nan", "recovery_for(P3, np.ones((3, 1)) * 0.1, [NAN])", NF),
    ("recfor-mimo-nonsquare", "recovery_for(StateSpace(A2, np.eye(2), C2), np.ones((2, 1)), [0.1], rho=0.1)", SH),
    # delta_convergence
    ("dc-one-Ts", "delta_convergence(A2, B2, C2, I2, [0.1])", IP),
    ("dc-Ts-neg", "delta_convergence(A2, B2, C2, I2, [0.1, -0.1])", IP),
    ("dc-Ts-zero", "delta_convergence(A2, B2, C2, I2, [0.1, 0.0])", IP),
    ("dc-Ts-nan", "delta_convergence(A2, B2, C2, I2, [0.1, NAN])", NF),
    ("dc-Ts-str", "delta_convergence(A2, B2, C2, I2, STR)", WRONGTYPE),
    ("dc-rho0", "delta_convergence(A2, B2, C2, I2, [0.1, 0.05], rho=0.0)", IP),
    ("dc-rho-nan", "delta_convergence(A2, B2, C2, I2, [0.1, 0.05], rho=NAN)", NF),
    ("dc-W-shape", "delta_convergence(A2, B2, C2, np.eye(3), [0.1, 0.05])", SH),
    ("dc-V-shape", "delta_convergence(A2, B2, C2, I2, [0.1, 0.05], V=np.eye(2))", SH),
    ("dc-V-zero", "delta_convergence(A2, B2, C2, I2, [0.1, 0.05], V=[[0.0]])", IP),
    ("dc-omega-nan", "delta_convergence(A2, B2, C2, I2, [0.1, 0.05], omega=[NAN])", NF),
    ("dc-A-nan", "delta_convergence([[NAN]], [[1.0]], [[1.0]], [[1.0]], [0.1, 0.05])", NF),
    ("dc-duplicate-Ts", "delta_convergence(A2, B2, C2, I2, [0.1, 0.1])", IP, FIN),
    ("dc-A-zero", "delta_convergence(np.zeros((1, 1)), [[1.0]], [[1.0]], [[1.0]], [0.1, 0.05])", TYPED, FIN),
    ("dc-nonsquare", "delta_convergence(A2, np.eye(2), C2, I2, [0.1, 0.05])", SH),
]

# ============================================================================
# adaptive
# ============================================================================

_sim = "simulate(P3, N=60, warmup=5, "
ADAPTIVE = [
    ("sim-plant-None", "simulate(None, Ts=0.5)", IP),
    ("sim-plant-str", "simulate('plant', Ts=0.5)", IP),
    # a 2×2 plant runs the multivariable loop (tests/test_mimo_bad_input.py); a non-square one is refused
    ("sim-plant-nonsquare", "simulate(DiscreteStateSpace(F2, np.ones((2, 1)), np.eye(2), Ts=0.5), N=50)", SH),
    ("sim-plant-D", "simulate(DiscreteStateSpace(F2, G2, H2, [[1.0]], Ts=0.5), N=50)", IP),
    ("sim-cont-plant-noTs", "simulate(StateSpace(A2, B2, C2), N=50)", IP),
    ("sim-plant-nan-duck", "simulate(types.SimpleNamespace(a=[NAN], b=[1.0], c=[], sigma2=0.1, Ts=0.5), N=50)", NF),
    ("sim-plant-inf-duck", "simulate(types.SimpleNamespace(a=[0.5], b=[INF], c=[], sigma2=0.1, Ts=0.5), N=50)", NF),
    ("sim-plant-sigma2-str-duck", "simulate(types.SimpleNamespace(a=[0.5], b=[1.0], c=[], sigma2='x', Ts=0.5), N=50)", IP),
    ("sim-plant-b-empty-duck", "simulate(types.SimpleNamespace(a=[0.5], b=[], c=[], sigma2=0.1, Ts=0.5), N=50)", SH),
    ("sim-plant-a-2d-duck", "simulate(types.SimpleNamespace(a=[[0.5, 0.2], [0.1, 0.0]], b=[1.0], c=[], sigma2=0.1, Ts=0.5), N=50)", SH),
    ("sim-plant-a-str-duck", "simulate(types.SimpleNamespace(a=['x'], b=[1.0], c=[], sigma2=0.1, Ts=0.5), N=50)", WRONGTYPE),
    ("sim-noTs", "simulate(P3n, N=50)", IP),
    ("sim-Ts-mismatch", "simulate(P3, Ts=0.2, N=50)", IP),
    ("sim-Ts0", "simulate(P3n, Ts=0.0, N=50)", IP),
    ("sim-Tsneg", "simulate(P3n, Ts=-0.5, N=50)", IP),
    ("sim-Tsnan", "simulate(P3n, Ts=NAN, N=50)", (NF, IP)),
    ("sim-Tsinf", "simulate(P3n, Ts=INF, N=50)", (NF, IP)),
    ("sim-Tsstr", "simulate(P3n, Ts='0.5', N=50)", IP),
    ("sim-Tsbool", "simulate(P3n, Ts=True, N=50)", IP),
    ("sim-Tscomplex", "simulate(P3n, Ts=0.5 + 0j, N=50)", IP),
    ("sim-N0", "simulate(P3, N=0)", IP),
    ("sim-Nneg", "simulate(P3, N=-5)", IP),
    ("sim-Nfloat", "simulate(P3, N=50.0)", IP),
    ("sim-Nstr", "simulate(P3, N='50')", IP),
    ("sim-Nbool", "simulate(P3, N=True)", IP),
    ("sim-NNone", "simulate(P3, N=None)", IP),
    ("sim-N-huge-traj", "simulate(P3, N=10**13, trajectories=True)", (IP, "MemoryError"), {"timeout": 60}),
    ("sim-order0", "simulate(P3, N=50, order=0)", IP),
    ("sim-order-float", "simulate(P3, N=50, order=2.5)", IP),
    ("sim-order-huge", "simulate(P3, N=50, order=10**9)", (IP, "MemoryError"), {"timeout": 60}),
    ("sim-order-huge-2", "simulate(P3, N=50, order=2**62)", (IP, "MemoryError"), {"timeout": 60}),
    ("sim-form-bad", _sim + "form='z')", IP),
    ("sim-form-None", _sim + "form=None)", IP),
    ("sim-cont-rho0", _sim + "form='continuous', rho=0.0)", IP),
    ("sim-rho-neg", _sim + "rho=-0.1)", IP),
    ("sim-rho-nan", _sim + "rho=NAN)", NF),
    ("sim-rho-str", _sim + "rho='0')", IP),
    ("sim-seed-neg", _sim + "seed=-1)", IP),
    ("sim-seed-float", _sim + "seed=1.5)", IP),
    ("sim-seed-str", _sim + "seed='1')", IP),
    ("sim-seed-bool", _sim + "seed=True)", IP),
    ("sim-seed-None", _sim + "seed=None)", IP),
    ("sim-seed-huge", _sim + "seed=2**70)", IP),
    ("sim-seed-u64max-legal", _sim + "seed=2**64 - 1)", None, FIN),
    ("sim-seed-npint-legal", _sim + "seed=np.int64(3))", None, FIN),
    ("sim-noise-len", _sim + "noise=np.zeros(59))", SH),
    ("sim-noise-nan", _sim + "noise=np.r_[np.zeros(59), NAN])", NF),
    ("sim-noise-2d", _sim + "noise=np.zeros((60, 1)))", SH),
    ("sim-noise-complex", _sim + "noise=np.zeros(60) + 1j)", IP),
    ("sim-noise-str", _sim + "noise=['a'] * 60)", WRONGTYPE),
    ("sim-noise-scalar", _sim + "noise=0.0)", SH),
    ("sim-theta0-len", _sim + "theta0=[0.0, 0.0])", SH),
    ("sim-theta0-nan", _sim + "theta0=[0.0, 0.0, NAN, 0.0])", NF),
    ("sim-theta0-complex", _sim + "theta0=np.zeros(4) + 1j)", IP),
    ("sim-theta0-str", _sim + "theta0=['a'] * 4)", WRONGTYPE),
    ("sim-P0-0", _sim + "P0=0.0)", IP),
    ("sim-P0-neg", _sim + "P0=-1.0)", IP),
    ("sim-P0-nan", _sim + "P0=NAN)", NF),
    ("sim-forget0", _sim + "forgetting=0.0)", IP),
    ("sim-forget-gt1", _sim + "forgetting=1.5)", IP),
    ("sim-forget-neg", _sim + "forgetting=-0.2)", IP),
    ("sim-forget-nan", _sim + "forgetting=NAN)", NF),
    ("sim-method-bad", _sim + "method='ls')", IP),
    ("sim-nc-gt-order", _sim + "method='rplr', nc=3)", IP),
    ("sim-nc-rls", _sim + "nc=1)", IP),
    ("sim-mu0", _sim + "form='continuous', mu=0.0)", IP),
    ("sim-window-0", _sim + "window=(0, 10))", IP),
    ("sim-window-reversed", _sim + "window=(30, 10))", IP),
    ("sim-window-past-N", _sim + "window=(1, 61))", IP),
    ("sim-window-float", _sim + "window=(1.5, 30))", IP),
    ("sim-window-str", _sim + "window='ab')", IP),
    ("sim-window-strnum", _sim + "window=('1', '30'))", IP),
    ("sim-window-1", _sim + "window=(5,))", IP),
    ("sim-window-3", _sim + "window=(1, 5, 9))", IP),
    ("sim-window-nan", _sim + "window=(NAN, 30))", IP),
    ("sim-decimate0", _sim + "decimate=0)", IP),
    ("sim-decimate-float", _sim + "decimate=2.5)", IP),
    ("sim-u_max0", _sim + "u_max=0.0)", IP),
    ("sim-u_max-nan", _sim + "u_max=NAN)", NF),
    ("sim-hg_min-neg", _sim + "hg_min=-1.0)", IP),
    ("sim-warmup-neg", "simulate(P3, N=60, warmup=-1)", IP),
    ("sim-warmup-float", "simulate(P3, N=60, warmup=2.5)", IP),
    ("sim-excitation-neg", _sim + "excitation=-1.0)", IP),
    ("sim-excitation-nan", _sim + "excitation=NAN)", NF),
    ("sim-nmp_rho-neg", _sim + "nmp_rho=-1.0)", IP),
    ("sim-sigma2-neg", _sim + "sigma2=-0.1)", IP),
    ("sim-sigma2-nan", _sim + "sigma2=NAN)", (IP, NF)),
    ("sim-sigma2-str", _sim + "sigma2='0.1')", IP),
    ("sim-impl-bad", _sim + "continuous_impl='foh')", IP),
    ("sim-hybrid-delta", _sim + "continuous_impl='hybrid')", IP),
    ("sim-hybrid-armax", _sim + "form='continuous', continuous_impl='hybrid')", IP),
    ("sim-hybrid-substeps0", "simulate(StateSpace(A2, B2, C2), Ts=0.5, N=50, form='continuous', continuous_impl='hybrid', substeps=0)", IP),
    ("sim-hybrid-mimo-setpoint", "simulate(StateSpace(A2, np.eye(2), np.eye(2)), Ts=0.5, N=50, form='continuous', continuous_impl='hybrid', r=[1.0, 0.0])", IP),
    ("sim-hybrid-mimo-discrete", "simulate(StateSpace(A2, np.eye(2), np.eye(2)).to_discrete(0.5), N=50, form='continuous', continuous_impl='hybrid')", IP),
    ("sim-hybrid-mimo", "simulate(StateSpace(A2, np.eye(2), np.eye(2)), Ts=0.5, N=50, form='continuous', continuous_impl='hybrid')", TYPED, FIN),
    # legal but hostile plants: the result must be finite (or a typed error)
    ("sim-b-zero-shift", "simulate(ARMAX([-0.5], [0.0], Ts=0.5), form='shift', N=300, order=1)", TYPED, FIN),
    ("sim-b-zero-delta", "simulate(ARMAX([-0.5], [0.0], Ts=0.5), form='delta', N=300, order=1)", TYPED, FIN),
    ("sim-b-zero-cont", "simulate(ARMAX([-0.5], [0.0], Ts=0.5), form='continuous', N=300, order=1)", TYPED, FIN),
    ("sim-b-zero-unstable", "simulate(ARMAX([-2.0], [0.0], Ts=0.5), form='shift', N=2000, order=1)", TYPED, FIN),
    ("sim-unstable-shift", "simulate(ARMAX([-2.0], [1.0], Ts=0.5), form='shift', N=2000, order=1)", TYPED, FIN),
    ("sim-unstable-delta", "simulate(ARMAX([-2.0], [1.0], Ts=0.5), form='delta', N=2000, order=1)", TYPED, FIN),
    ("sim-unstable-cont", "simulate(ARMAX([-2.0], [1.0], Ts=0.5), form='continuous', N=2000, order=1)", TYPED, FIN),
    ("sim-very-unstable-shift", "simulate(ARMAX([-50.0], [1.0], Ts=0.5), form='shift', N=2000, order=2)", TYPED, FIN),
    ("sim-very-unstable-delta", "simulate(ARMAX([-50.0, 3.0], [1.0, 0.2], Ts=0.5), form='delta', N=2000)", TYPED, FIN),
    ("sim-very-unstable-cont", "simulate(ARMAX([-50.0, 3.0], [1.0, 0.2], Ts=0.5), form='continuous', N=2000)", TYPED, FIN),
    ("sim-unstable-fixed-theta", "simulate(ARMAX([-2.0], [1.0], Ts=0.5), form='shift', N=3000, order=1, estimate=False)", TYPED, FIN),
    ("sim-unstable-no-traj", "simulate(ARMAX([-3.0], [1.0], Ts=0.5), form='shift', N=5000, order=1, estimate=False, trajectories=False)", TYPED, FIN),
    ("sim-unstable-saturated", "simulate(ARMAX([-2.0], [1.0], Ts=0.5), form='shift', N=3000, order=1, u_max=1e-3)", TYPED, FIN),
    ("sim-unstable-ss", "simulate(DiscreteStateSpace([[3.0]], [[1.0]], [[1.0]], Ts=0.5), form='delta', N=2000, order=1)", TYPED, FIN),
    ("sim-unstable-cont-plant", "simulate(StateSpace([[2.0]], [[1.0]], [[1.0]]), Ts=0.5, form='continuous', N=2000, order=1)", TYPED, FIN),
    ("sim-unstable-hybrid", "simulate(StateSpace([[2.0]], [[1.0]], [[1.0]]), Ts=0.5, form='continuous', continuous_impl='hybrid', N=2000, order=1)", TYPED, FIN),
    ("sim-nmp-plant", "simulate(ARMAX([-0.5], [1.0, -3.0], Ts=0.5), form='shift', N=1000, order=2)", TYPED, FIN),
    ("sim-integrator", "simulate(ARMAX([-1.0], [1.0], Ts=0.5), form='delta', N=1000, order=1)", TYPED, FIN),
    ("sim-huge-noise", "simulate(P3, N=300, sigma2=1e300)", TYPED, FIN),
    ("sim-huge-theta0", "simulate(P3, N=300, theta0=[1e300, 1e300, 1e300, 1e300])", TYPED, FIN),
    ("sim-tiny-Ts-delta", "simulate(ARMAX([-0.5], [1.0], Ts=1e-300), form='delta', N=200, order=1)", TYPED, FIN),
    ("sim-tiny-Ts-cont", "simulate(ARMAX([-0.5], [1.0], Ts=1e-300), form='continuous', N=200, order=1)", TYPED, FIN),
    ("sim-forget-tiny", "simulate(P3, N=300, forgetting=1e-300)", TYPED, FIN),
    ("sim-P0-huge", "simulate(P3, N=300, P0=1e300)", TYPED, FIN),
    ("sim-P0-tiny", "simulate(P3, N=300, P0=1e-320)", TYPED, FIN),
    # monte_carlo
    ("mc-seeds-empty", "monte_carlo(P3, seeds=[], N=50)", IP),
    ("mc-seeds-neg", "monte_carlo(P3, seeds=[-1], N=50)", IP),
    ("mc-seeds-float", "monte_carlo(P3, seeds=[1.5], N=50)", IP),
    ("mc-seeds-str", "monte_carlo(P3, seeds=['a'], N=50)", IP),
    ("mc-seeds-numstr", "monte_carlo(P3, seeds=['1'], N=50)", IP),
    ("mc-seeds-bool", "monte_carlo(P3, seeds=[True, False], N=50)", IP),
    ("mc-seeds-None", "monte_carlo(P3, seeds=None, N=50)", IP),
    ("mc-seeds-count-zero", "monte_carlo(P3, seeds=0, N=50)", IP),  # a count (as sweep takes it) >= 1
    ("mc-seeds-bool-count", "monte_carlo(P3, seeds=True, N=50)", IP),
    ("mc-seeds-huge", "monte_carlo(P3, seeds=[2**70], N=50)", IP),
    ("mc-seeds-nan", "monte_carlo(P3, seeds=[NAN], N=50)", IP),
    ("mc-seeds-array-legal", "monte_carlo(P3, seeds=np.arange(3), N=50).var", None, FIN),
    ("mc-threads0", "monte_carlo(P3, seeds=[1, 2], N=50, threads=0)", IP),
    ("mc-threads-float", "monte_carlo(P3, seeds=[1, 2], N=50, threads=1.5)", IP),
    ("mc-threads-huge", "monte_carlo(P3, seeds=[1, 2], N=50, threads=10**6)", IP, {"finite_ok": True, "timeout": 20}),
    ("mc-N0", "monte_carlo(P3, seeds=[1], N=0)", IP),
    ("mc-window", "monte_carlo(P3, seeds=[1], N=50, window=(40, 60))", IP),
    ("mc-window-float", "monte_carlo(P3, seeds=[1], N=50, window=(1.5, 30))", IP),
    ("mc-noise-kw", "monte_carlo(P3, seeds=[1], N=50, noise=np.zeros(50))", IP),
    ("mc-hybrid", "monte_carlo(P3, seeds=[1], N=50, form='continuous', continuous_impl='hybrid')", IP),
    ("mc-plant-None", "monte_carlo(None, seeds=[1], N=50, Ts=0.5)", IP),
    ("mc-Ts-mismatch", "monte_carlo(P3, seeds=[1], N=50, Ts=0.2)", IP),
    ("mc-Tsstr", "monte_carlo(P3n, seeds=[1], N=50, Ts='0.5')", IP),
    ("mc-rho-neg", "monte_carlo(P3, seeds=[1], N=50, rho=-1.0)", IP),
    ("mc-forget-gt1", "monte_carlo(P3, seeds=[1], N=50, forgetting=1.1)", IP),
    ("mc-order0", "monte_carlo(P3, seeds=[1], N=50, order=0)", IP),
    ("mc-order-huge", "monte_carlo(P3, seeds=[1], N=50, order=10**9)", (IP, "MemoryError"), {"timeout": 60}),
    ("mc-unstable", "monte_carlo(ARMAX([-2.0], [1.0], Ts=0.5), seeds=range(8), N=2000, order=1, form='shift')", TYPED, FIN),
    ("mc-unstable-fixed", "monte_carlo(ARMAX([-2.0], [1.0], Ts=0.5), seeds=range(4), N=3000, order=1, estimate=False)", TYPED, FIN),
    ("mc-b-zero", "monte_carlo(ARMAX([-0.5], [0.0], Ts=0.5), seeds=range(4), N=300, order=1)", TYPED, FIN),
    # AdaptiveController
    ("ac-Ts-missing", "AdaptiveController(form='shift')", IP),  # no default sampling period
    ("ac-Ts-missing-p2", "AdaptiveController(form='shift', p=2)", IP),
    ("ac-Ts0", "AdaptiveController(Ts=0.0)", IP),
    ("ac-Tsneg", "AdaptiveController(Ts=-1.0)", IP),
    ("ac-Tsnan", "AdaptiveController(Ts=NAN)", NF),
    ("ac-TsNone", "AdaptiveController(Ts=None)", IP),
    ("ac-Tsstr", "AdaptiveController(Ts='0.5')", IP),
    ("ac-form-bad", "AdaptiveController(form='z', Ts=0.5)", IP),
    ("ac-order0", "AdaptiveController(Ts=0.5, order=0)", IP),
    ("ac-order-huge", "AdaptiveController(Ts=0.5, order=10**9)", (IP, "MemoryError"), {"timeout": 60}),
    ("ac-order-huge-2", "AdaptiveController(Ts=0.5, order=2**62)", (IP, "MemoryError"), {"timeout": 60}),
    ("ac-seed-neg", "AdaptiveController(Ts=0.5, seed=-1)", IP),
    ("ac-seed-float", "AdaptiveController(Ts=0.5, seed=1.5)", IP),
    ("ac-seed-huge", "AdaptiveController(Ts=0.5, seed=2**70)", IP),
    ("ac-forget-gt1", "AdaptiveController(Ts=0.5, forgetting=2.0)", IP),
    ("ac-cont-rho0", "AdaptiveController(form='continuous', Ts=0.5, rho=0.0)", IP),
    ("ac-theta0-len", "AdaptiveController(Ts=0.5, theta0=[0.0])", SH),
    ("ac-theta0-nan", "AdaptiveController(Ts=0.5, theta0=[0.0, 0.0, NAN, 0.0])", NF),
    ("ac-P0-neg", "AdaptiveController(Ts=0.5, P0=-1.0)", IP),
    ("ac-step-str", "AdaptiveController(form='shift', Ts=0.5).step('a')", IP),
    ("ac-step-None", "AdaptiveController(form='shift', Ts=0.5).step(None)", IP),
    ("ac-step-array", "AdaptiveController(form='shift', Ts=0.5).step(np.array([1.0, 2.0]))", (SH, IP)),
    ("ac-step-complex", "AdaptiveController(form='shift', Ts=0.5).step(1j)", IP),
    ("ac-step-nan", """
        c = AdaptiveController(form='shift', Ts=0.5)
        return [c.step(0.1) for _ in range(20)] + [c.step(NAN)] + [c.step(0.1) for _ in range(20)]
        """, NF, FIN),
    ("ac-step-inf", """
        c = AdaptiveController(form='delta', Ts=0.5)
        return [c.step(0.1) for _ in range(20)] + [c.step(INF)] + [c.step(0.1) for _ in range(20)]
        """, NF, FIN),
    ("ac-step-nan-then-state", """
        c = AdaptiveController(form='shift', Ts=0.5)
        for _ in range(20):
            c.step(0.1)
        try:
            c.step(NAN)
        except NonFiniteError:
            pass
        return [c.step(0.1) for _ in range(20)] + [c.theta, c.control_gain, c.filter_gain]
        """, None, FIN),
    ("ac-step-huge", """
        c = AdaptiveController(form='shift', Ts=0.5)
        return [c.step(1e308 * (-1) ** k) for k in range(200)] + [c.theta]
        """, TYPED, FIN),
    ("ac-unstable-loop", """
        c = AdaptiveController(form='shift', Ts=0.5, order=1, estimate=False)
        y, u = 0.1, 0.0
        out = []
        for _ in range(3000):
            u = c.step(y)
            y = 2.0 * y + u
            out.append(u)
        return out
        """, TYPED, FIN),
    ("ac-set_theta-len", "AdaptiveController(Ts=0.5).set_theta([0.0])", SH),
    ("ac-set_theta-nan", "AdaptiveController(Ts=0.5).set_theta([0.0, 0.0, NAN, 0.0])", NF),
    ("ac-set_theta-str", "AdaptiveController(Ts=0.5).set_theta('abcd')", WRONGTYPE),
]


# ============================================================================
# tests
# ============================================================================

# Run in a fresh interpreter only (see the module docstring): astronomical allocations,
# where a failed allocation aborts the process, and the Rust estimator, controller and
# Riccati solver fed extreme values.
SMOKE = (
    "sim-N-huge-traj",         # a recording of 10**13 samples
    "sim-order-huge",          # estimator / controller of order 10**9
    "sim-order-huge-2",        # ... and 2**62
    "mc-order-huge",
    "mc-threads-huge",         # 10**6 worker threads
    "ac-order-huge",
    "ac-order-huge-2",
    "est-huge-order",          # Rust estimator of order 10**9 + 10**9
    "est-huge-order-2",        # ... and 2**40
    "estimate-huge-order",
    "armax-polynomials-huge",  # a polynomial of degree 10**15
    "dare-huge-arr",           # Rust Riccati solver at 1e200
    "care-tiny-r",             # ... with R = 1e-320 (denormal)
    "ac-step-huge",            # Rust controller fed +-1e308
    "sim-P0-tiny",             # Rust estimator with P0 = 1e-320
)

GROUPS = {"models": MODELS, "riccati": RICCATI, "estimation": ESTIMATION, "ltr": LTR,
          "adaptive": ADAPTIVE}
_ALL = [c for g in GROUPS.values() for c in g]
assert len({c[0] for c in _ALL}) == len(_ALL), "case ids must be unique"
assert set(SMOKE) <= {c[0] for c in _ALL}, set(SMOKE) - {c[0] for c in _ALL}


def _in_process(cases):
    return params([c for c in cases if c[0] not in SMOKE])


def _check(name, code, exc, kw):
    run_case_in_process(code, exc or "_Never", name=name, **kw)


@pytest.mark.parametrize("name, code, exc, kw", _in_process(MODELS))
def test_models(name, code, exc, kw):
    _check(name, code, exc, kw)


@pytest.mark.parametrize("name, code, exc, kw", _in_process(RICCATI))
def test_riccati(name, code, exc, kw):
    _check(name, code, exc, kw)


@pytest.mark.parametrize("name, code, exc, kw", _in_process(ESTIMATION))
def test_estimation(name, code, exc, kw):
    _check(name, code, exc, kw)


@pytest.mark.parametrize("name, code, exc, kw", _in_process(LTR))
def test_ltr(name, code, exc, kw):
    _check(name, code, exc, kw)


@pytest.mark.parametrize("name, code, exc, kw", _in_process(ADAPTIVE))
def test_adaptive(name, code, exc, kw):
    _check(name, code, exc, kw)


@pytest.mark.parametrize("name, code, exc, kw", params([c for c in _ALL if c[0] in SMOKE]))
def test_subprocess_smoke(name, code, exc, kw):
    run_case(code, exc or "_Never", **kw)


def test_legal_none_of_the_above_raise():
    """Sanity: both runners pass a legal call that returns finite values, fail a NaN one,
    an untyped exception and a missing one; the in-process runner fails a panic-like
    ``BaseException`` and ``SystemExit`` and lets ``KeyboardInterrupt`` through."""
    legal = "dare([[2.0]], [[1.0]], [[1.0]], [[1.0]])"
    for runner in (run_case, run_case_in_process):
        runner(legal, "LqgltrError", finite_ok=True)
        runner("dare([[NAN]], [[1.0]], [[1.0]], [[1.0]])", "NonFiniteError")
        for bad, kw, what in [
            ("np.array([NAN])", {"finite_ok": True}, "non-finite result silently"),
            ("1 / 0", {}, "wrong exception: WRONG builtins.ZeroDivisionError"),
            ("np.ones(2)", {}, "raised nothing"),
        ]:
            with pytest.raises(pytest.fail.Exception, match=what):
                runner(bad, "LqgltrError", **kw)
    for bad, what in [
        ("raise type('PanicException', (BaseException,), {'__module__': 'pyo3_runtime'})('boom')",
         "pyo3_runtime.PanicException : boom"),
        ("raise SystemExit(0)", "SystemExit"),
        ("raise GeneratorExit('g')", "GeneratorExit : g"),
    ]:
        with pytest.raises(pytest.fail.Exception, match=what):
            run_case_in_process(bad, "LqgltrError", finite_ok=True)
    with pytest.raises(KeyboardInterrupt):
        run_case_in_process("raise KeyboardInterrupt", "LqgltrError")
    # fixtures are private to a case
    run_case_in_process("""
        F2[0, 0] = NAN
        P3.a[0] = NAN
        return None
        """, "_Never", finite_ok=True)
    run_case_in_process("""
        assert np.isfinite(F2).all() and np.isfinite(P3.a).all()
        return F2
        """, "_Never", finite_ok=True)
    # the case ran with warnings ignored; the filters are restored afterwards
    filters = list(warnings.filters)
    run_case_in_process("warnings.warn('x', NonMinimumPhaseWarning)", "_Never", finite_ok=True)
    assert warnings.filters == filters


@pytest.mark.skipif(os.name != "posix", reason="faulthandler's exit on timeout, POSIX signals")
def test_watchdog_stops_a_hung_case():
    """A case that outlives its timeout kills the run, with a traceback naming the case."""
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {os.path.dirname(os.path.abspath(__file__))!r})
        import test_bad_input as t
        t.run_case_in_process("__import__('time').sleep(30)", "LqgltrError", timeout=1,
                              name="the-hung-one")
        print("not stopped")
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr[-800:])
    assert "not stopped" not in p.stdout
    assert "<bad-input case the-hung-one>" in p.stderr, p.stderr[-800:]


# ============================================================================
# command line: bad usage exits with status 2 and a message, never a traceback
# ============================================================================

CLI_USAGE = [
    ("no-args", []),
    ("unknown-command", ["bogus"]),
    ("unknown-option", ["reproduce", "--bogus"]),
    ("seeds-0", ["reproduce", "--seeds", "0"]),
    ("seeds-neg", ["reproduce", "--seeds", "-3"]),
    ("seeds-str", ["reproduce", "--seeds", "many"]),
    ("seeds-float", ["reproduce", "--seeds", "2.5"]),
    ("seeds-empty", ["reproduce", "--seeds", ""]),
    ("seeds-missing-value", ["reproduce", "--seeds"]),
    ("sens-seeds-0", ["reproduce", "--sensitivity-seeds", "0"]),
    ("threads-0", ["reproduce", "--threads", "0"]),
    ("threads-str", ["reproduce", "--threads", "x"]),
    ("ltr-no-out", ["ltr"]),
    ("ltr-dpi-str", ["ltr", "--out", "OUT", "--dpi", "high"]),
    ("ltr-dpi-0", ["ltr", "--out", "OUT", "--dpi", "0"]),
    ("ltr-dpi-neg", ["ltr", "--out", "OUT", "--dpi", "-5"]),
    ("ltr-out-is-file", ["ltr", "--out", "FILE"]),
    ("reproduce-out-is-file", ["reproduce", "--out", "FILE", "--seeds", "1", "--no-sensitivity",
                               "--no-ltr", "--quiet"]),
]
# also run as ``python -c`` (the interpreter's own exit status and stderr)
CLI_SMOKE = ("no-args", "seeds-str", "reproduce-out-is-file")
assert set(CLI_SMOKE) <= {i for i, _ in CLI_USAGE}


def _cli_argv(argv, tmp_path):
    f = tmp_path / "a_file"
    f.write_text("not a directory\n")
    return [str(tmp_path / "out") if a == "OUT" else str(f) if a == "FILE" else a for a in argv]


def _exit_status(code):
    """The exit status of ``sys.exit(code)``."""
    if code is None:
        return 0
    return code if isinstance(code, int) else 1


@pytest.mark.parametrize("argv", [pytest.param(a, id=i) for i, a in CLI_USAGE])
def test_cli_bad_usage(argv, tmp_path, capsys, monkeypatch):
    from lqgltr.cli import main

    argv = _cli_argv(argv, tmp_path)
    monkeypatch.chdir(tmp_path)
    cmd = f"lqgltr {' '.join(argv)}"
    faulthandler.dump_traceback_later(120, exit=True, file=_watchdog_file())
    try:
        try:
            status = _exit_status(main(argv))
        except SystemExit as e:
            status = _exit_status(e.code)
            if not isinstance(e.code, (int, type(None))):
                print(e.code, file=sys.stderr)  # what the interpreter prints on exit
        except KeyboardInterrupt:
            raise
        except BaseException as e:  # would be a traceback on the command line
            pytest.fail(f"{cmd}: traceback: {_type_name(e)}: {e}")
    finally:
        faulthandler.cancel_dump_traceback_later()
    err = capsys.readouterr().err
    assert "Traceback" not in err, f"{cmd}: traceback\n{err[-1500:]}"
    assert status == 2, f"{cmd}: exit status {status}, expected 2; stderr: {err[-500:]}"
    assert err.strip(), "no message on stderr"


@pytest.mark.parametrize("argv", [pytest.param(a, id=i) for i, a in CLI_USAGE if i in CLI_SMOKE])
def test_cli_bad_usage_subprocess(argv, tmp_path):
    argv = _cli_argv(argv, tmp_path)
    code = (
        "import sys\nfrom lqgltr.cli import main\n"
        f"sys.exit(main({argv!r}))\n"
    )
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=120, cwd=tmp_path)
    except subprocess.TimeoutExpired:
        pytest.fail(f"lqgltr {' '.join(argv)}: no exit within 120 s")
    assert "Traceback" not in p.stderr, f"lqgltr {' '.join(argv)}: traceback\n{p.stderr[-1500:]}"
    assert p.returncode == 2, (
        f"lqgltr {' '.join(argv)}: exit status {p.returncode}, expected 2; stderr: {p.stderr[-500:]}"
    )
    assert p.stderr.strip(), "no message on stderr"

