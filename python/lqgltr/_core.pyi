"""Type stubs of the Rust extension ``lqgltr._core`` (built from ``rust/src/py``).

The documented interface is the Python layer (``lqgltr.riccati``,
``lqgltr.estimation``, ``lqgltr.adaptive``, ``lqgltr.config``); these functions take
what that layer has converted (float64 arrays, ``float``, ``int``) and check the
meaning of the values themselves, raising the typed errors of :mod:`lqgltr.errors`.
"""

from typing import Any, Optional, Protocol, Sequence, Tuple, TypedDict, TypeVar, Union

import numpy as np
import numpy.typing as npt
from typing_extensions import NotRequired, disjoint_base

from .config import LoopConfig  # the core reads its fields by name

_F64 = npt.NDArray[np.float64]
_T = TypeVar("_T")

class _TimeBaseLike(Protocol):
    @property
    def kind(self) -> str: ...
    @property
    def Ts(self) -> Optional[float]: ...

_Form = Union[str, _TimeBaseLike]

#: A set point or load disturbance: the same value at every sample, or N samples.
_Signal = Union[float, _F64]

class _Safeguards(TypedDict):
    small_hg: int
    riccati_failed: int
    nonfinite_estimate: int
    unstable_zero: int
    ringing_zero: int
    unstable_noise_model: int
    saturated: int
    nonfinite_control: int
    unstable_loop: int
    fallback: int
    open_loop: int
    fragile_design: int

__all__ = [
    "__version__",
    "dare",
    "care",
    "kalman_gains",
    "Estimator",
    "shift_to_delta",
    "delta_to_shift",
    "LOOP_MAX_ORDER",
    "ESTIMATOR_MAX_ORDER",
    "SAFEGUARDS",
    "EVENT_KINDS",
    "MAX_THREADS",
    "loop_defaults",
    "check_config",
    "simulate",
    "monte_carlo",
    "check_monte_carlo",
    "lane_width",
    "schedule_coefficients",
    "_AdaptiveController",
    "MIMO_MAX_CHANNELS",
    "MIMO_DEFAULT_MAX_COND",
    "mimo_shift_to_delta",
    "mimo_delta_to_shift",
    "mimo_monic_to_delta",
    "zoh",
    "charpoly",
    "markov_numerators",
    "observability_fraction",
]

__version__: str
#: Largest model order of the adaptive loop (``adaptive::MAX_ORDER``).
LOOP_MAX_ORDER: int
#: Largest order ``na``, ``nb`` or ``nc`` of an estimator (``estimate::MAX_ORDER``).
ESTIMATOR_MAX_ORDER: int
#: The safeguard counters' names, in the order of ``adaptive::Safeguards::named`` (the
#: keys of ``_Safeguards``).
SAFEGUARDS: tuple[str, ...]
#: The event kinds' names (``adaptive::EventKind::ALL``): the safeguards', then the alarms'.
EVENT_KINDS: tuple[str, ...]
#: Most Monte Carlo worker threads (``montecarlo::MAX_THREADS``).
MAX_THREADS: int

# ---------------------------------------------------------------- Riccati and Kalman

def dare(
    a: _F64, b: _F64, q: _F64, r: _F64, x0: Optional[_F64] = None, s: Optional[_F64] = None, e: Optional[_F64] = None
) -> Tuple[_F64, float, int]:
    """Stabilising DARE solution: (X, relative residual, iterations)."""

def care(
    a: _F64, b: _F64, q: _F64, r: _F64, x0: Optional[_F64] = None, s: Optional[_F64] = None, e: Optional[_F64] = None
) -> Tuple[_F64, float, int]:
    """Stabilising CARE solution: (X, relative residual, iterations)."""

def kalman_gains(f: _F64, h: _F64, sw: _F64, sv: _F64) -> Tuple[_F64, _F64, _F64, _F64]:
    """Stationary Kalman gains (4), (8) and the solution of (5): (Kp, Kf, P, S)."""

# ---------------------------------------------------------------- estimation

@disjoint_base
class Estimator:
    """Streaming RLS / RPLR / RPEM estimator of p channels, shift (37) or delta (42) form."""

    def __new__(
        cls: type[_T],
        na: int,
        nb: int,
        nc: int,
        method: str,
        form: _Form,
        ts: Optional[float],
        forgetting: float,
        p0: Union[float, _F64],
        theta0: Optional[_F64],
        max_trace: Optional[float] = None,
        p: int = 1,
        variable_forgetting: float = 0.0,
        directional_forgetting: bool = False,
        covariance_reset: float = 0.0,
    ) -> _T: ...
    def update(self, y: Any, u_prev: Any) -> Any:
        """One sample; returns the prediction error (p > 1: an array; NaN for a skipped sample)."""
    def run(self, y: _F64, u: _F64, u_before: Sequence[float]) -> _F64:
        """The estimate after each sample of an (N, p) record, (N, d, p)."""
    @property
    def theta(self) -> _F64:
        """Current estimate (a copy): (d,), or (d, p) for p > 1."""
    @property
    def p(self) -> int:
        """The number of channels."""
    @property
    def orders(self) -> Tuple[int, int, int]:
        """(na, nb, nc)."""
    @property
    def P(self) -> _F64:
        """Current covariance U D Uᵀ."""
    @property
    def d_factor(self) -> _F64:
        """The diagonal factor D of P = U D Uᵀ."""
    def set_theta(self, theta: _F64) -> None:
        """Replace the estimate (finite, length na + nb + nc)."""
    def shift_polynomials(self) -> Tuple[_F64, _F64, _F64]:
        """(a, b, c) in shift form; (k, p, p) arrays for p > 1."""
    @property
    def n_skipped(self) -> int:
        """Samples dropped for non-finite data or an overflowing update."""
    @property
    def n_overflowed(self) -> int:
        """Of n_skipped: finite samples above data_limit or whose update overflowed float64."""
    @property
    def data_limit(self) -> float:
        """The largest |y|, |u_prev| an update takes."""
    def _getstate(self) -> bytes:
        """The complete state as a versioned blob (rust/src/state.rs)."""
    def _setstate(self, blob: bytes) -> None:
        """Restore a blob of _getstate from an estimator of the same layout."""
    def _layout(self) -> Tuple[int, int, int, int, str, str, Optional[float]]:
        """(p, na, nb, nc, method, form, Ts)."""
    @property
    def n_projected(self) -> int:
        """RPEM steps halved, or taken without their C part, to keep C stable."""
    @property
    def max_trace(self) -> float:
        """The bound on tr P against wind-up."""
    @property
    def variable_forgetting(self) -> float:
        """The information constant of variable forgetting (0: the constant factor)."""
    @property
    def forgetting(self) -> float:
        """The forgetting factor (with variable forgetting, its lower bound)."""
    @property
    def directional_forgetting(self) -> bool:
        """Whether the forgetting is directional (along the regressor only)."""
    @property
    def covariance_reset(self) -> float:
        """The trace below which P is reset to P0 (0: off)."""
    @property
    def n_resets(self) -> int:
        """The number of covariance resets so far."""

def shift_to_delta(a: _F64, b: _F64, c: _F64, ts: float) -> Tuple[_F64, _F64, _F64]:
    """Eq. (42), each polynomial with its own order: (alpha, beta, gamma); ts > 0."""

def delta_to_shift(alpha: _F64, beta: _F64, gamma: _F64, ts: float) -> Tuple[_F64, _F64, _F64]:
    """Inverse of shift_to_delta: (a, b, c); ts > 0."""

# ---------------------------------------------------------------- continuous plant → sampled model
# fixed order of operations, no BLAS: the same bits on every CPU (rust/src/sampling.rs)

def zoh(a: _F64, b: _F64, ts: float) -> Tuple[_F64, _F64]:
    """Zero-order hold of x' = Ax + Bu: (F, G) from exp([[A, B], [0, 0]] ts)."""

def charpoly(m: _F64) -> _F64:
    """det(zI - M), descending, monic: (n + 1,)."""

def markov_numerators(f: _F64, g: _F64, h: _F64, acoef: _F64) -> _F64:
    """B_k = sum_{i<k} A_i H F^(k-i-1) G for the (K p, p) blocks A_1 … A_K: (K p, m)."""

def observability_fraction(f: _F64, h: _F64) -> Optional[Tuple[_F64, float]]:
    """[A_nu … A_1] = -H F^nu O_nu^-1 as (nu p, p) blocks A_1 … A_nu, and cond_1(O_nu); None if O_nu is singular."""

# ---------------------------------------------------------------- the adaptive loop

def loop_defaults(form: Optional[_Form] = None) -> dict[str, Any]:
    """The core's default configuration (Config::new) for form, LoopConfig's names."""

def check_config(config: LoopConfig) -> None:
    """Validate a LoopConfig in the core (Config::validate); raises the typed error."""

class _Trajectories(TypedDict):
    """What a closed-loop run returns besides its statistics, one channel or p."""

    t: npt.NDArray[np.uint64]
    y: _F64
    u: _F64
    theta: _F64
    n: int
    safeguards: _Safeguards
    final_theta: _F64
    control_gain: _F64
    filter_gain: _F64
    diverged_at: Optional[int]

class _SimulationDict(_Trajectories):
    """Single-channel plant: numbers; p × p plant: (p,) arrays."""

    var: Any
    ms: Any
    ms_u: Any
    window_mean: Any
    events: dict[str, Any]
    events_dropped: int
    telemetry: dict[str, Any]

def simulate(
    plant: dict[str, Any],
    config: LoopConfig,
    n: int,
    sigma: Sequence[float],
    seed: int,
    noise: Optional[_F64],
    window: Tuple[int, int],
    trajectories: bool,
    decimate: int,
    r: Optional[_Signal] = None,
    load: Optional[_Signal] = None,
    theta0: Optional[_F64] = None,
    max_cond: Optional[float] = None,
    substeps: Optional[int] = None,
    events: int = 0,
    telemetry: int = 0,
    burst: float = 0.0,
    windup: float = 0.0,
) -> _SimulationDict:
    """Closed loop on a single-channel ARMAX ({a, b, c}) or state-space ({F, G, H, K})
    plant, or a p × p one ({p, a, b, c}, {n, p, F, G, H, K}); sigma is the noise
    covariance (p² numbers), r and load an optional set point and input load. A
    continuous plant ({A, B, C}, {p, A, B, C}) runs the hybrid simulation (substeps
    Runge-Kutta steps per sample). events: keep up to this many safeguard events;
    telemetry: a frozen-loop row every this many samples (0: off); burst, windup: the
    alarms' thresholds (0: off)."""

_U64Array = npt.NDArray[np.uint64]

class _MonteCarloDict(TypedDict):
    var: _F64
    ms: _F64
    ms_u: _F64
    diverged_at: list[int]
    safeguards: _Safeguards
    seed_safeguards: dict[str, _U64Array]
    telemetry: NotRequired[list[dict[str, Any]]]
    switches: NotRequired[dict[str, _F64]]  # peak, recovery, b1_error: (S, K) each

class _Runs(TypedDict, total=False):
    """What every seed's run of a Monte Carlo study shares (the core's montecarlo::Runs);
    theta0 and max_cond for p × p plants only."""

    plant: dict[str, Any]
    config: LoopConfig
    n: int
    window: Tuple[int, int]
    sigma: Sequence[float]
    r: Optional[Any]
    load: Optional[Any]
    theta0: Optional[_F64]
    max_cond: float
    telemetry: int  # a telemetry row every this many samples in every run (0: off)
    switches: dict[str, Any]  # the switch measures: starts, levels, b1, band, width

def monte_carlo(runs: _Runs, seeds: Sequence[int], threads: Optional[int] = None) -> _MonteCarloDict:
    """One run per seed in parallel; per-seed statistics ((S,) or (S, p)), safeguards summed."""

def check_monte_carlo(runs: _Runs, seeds: Sequence[int], threads: Optional[int] = None) -> None:
    """Raise what monte_carlo would raise before it starts; run nothing."""

def schedule_coefficients(schedule: dict[str, Any], t: Sequence[int]) -> _F64:
    """The coefficients [a | b | c] of a scheduled ARMAX plant at the 1-based samples t, (len(t), k)."""

def lane_width(config: LoopConfig) -> int:
    """SIMD lanes monte_carlo runs this configuration on (1: the scalar engine), after LQGLTR_LANES."""

@disjoint_base
class _AdaptiveController:
    """The adaptive controller of p channels: step(y) -> u (numbers for one, arrays for p)."""

    def __new__(cls: type[_T], config: LoopConfig, seed: int = 0, p: int = 1,
                theta0: Optional[Sequence[float]] = None, max_cond: float = ...) -> _T: ...
    def step(self, y: Any, r: Any = 0.0) -> Any:
        """One sample: y[t] and the set point r[t] in, u[t] out."""
    @property
    def p(self) -> int:
        """Number of channels."""
    def get_state(self) -> _F64:
        """The complete state as a flat float64 array (state_size entries)."""
    def set_state(self, state: _F64) -> None:
        """Continue from a get_state of a controller of the same configuration."""
    @property
    def state_size(self) -> int:
        """Length of get_state()."""
    @property
    def tracking(self) -> bool:
        """In set-point mode (offset term, or a nonzero r given once)."""
    @property
    def theta(self) -> _F64:
        """Current estimate: (d,), or Θ (d, p)."""
    def set_theta(self, theta: Sequence[float]) -> None:
        """Replace the estimate (finite; Θ column after column for p channels)."""
    def _inject_theta(self, theta: Sequence[float]) -> None:
        """Fault injection: the next redesign sees theta (NaN allowed)."""
    @property
    def control_gain(self) -> _F64:
        """Kc of the current design (u = Kc x̂)."""
    @property
    def filter_gain(self) -> _F64:
        """kp / kpδ of the current design, or Kf (36) for continuous."""
    @property
    def has_design(self) -> bool:
        """True once a design has been accepted."""
    @property
    def safeguards(self) -> _Safeguards:
        """How often each safeguard acted."""
    @property
    def _recent_events(self) -> dict[str, Any]:
        """The last safeguard events: t (uint64), kind (names), value columns."""
    def _frozen_loop(self) -> Optional[dict[str, _F64]]:
        """F, G, A, B, C, D, Kp of the current design's frozen loop (shift units), or None."""
    def _getstate(self) -> bytes:
        """The complete state as a versioned blob (rust/src/state.rs)."""
    def _setstate(self, blob: bytes) -> None:
        """Restore a blob of _getstate from a controller of this configuration."""

# ---------------------------------------------------------------- the multivariable loop (lqgltr.mimo)

#: Most channels p of the multivariable loop (``mimo::MAX_CHANNELS``).
MIMO_MAX_CHANNELS: int
#: Default bound on cond(HG) of the multivariable cheap-control design.
MIMO_DEFAULT_MAX_COND: float

def mimo_shift_to_delta(
    a: Sequence[float], b: Sequence[float], c: Sequence[float], p: int, ts: float
) -> Tuple[list, list, list]:
    """Eq. (42) entry by entry, each matrix polynomial with its own degree (estimator parametrisation)."""

def mimo_delta_to_shift(
    alpha: Sequence[float], beta: Sequence[float], gamma: Sequence[float], p: int, ts: float
) -> Tuple[list, list, list]:
    """Inverse of mimo_shift_to_delta."""

def mimo_monic_to_delta(m: Sequence[float], p: int, ts: float, inverse: bool) -> list:
    """Ts⁻ᵏ M(1 + Ts γ) of a monic matrix polynomial (or the inverse)."""
