"""The adaptive controller as a python-control system (private; the public names are
:meth:`lqgltr.AdaptiveController.to_control` and
:func:`lqgltr.interop.adaptive_controller_to_control`).

python-control's discrete-time ``NonlinearIOSystem`` wants the update and output as
functions of ``(t, x, u, params)`` with a numeric state vector ``x``. The vector is
the controller's complete flat state (``AdaptiveController.get_state``), and each
evaluation loads it into a private copy of the controller, steps it once and reads
the output and the next state back: a pure function of ``(x, y, r)`` (``y`` and ``r``
of length ``p`` each for the ``p × p`` controller), as
python-control needs (its interconnections evaluate outputs several times per
sample to resolve direct feedthrough). The last evaluation is cached.
"""

from __future__ import annotations

from typing import Any, Optional, cast

import numpy as np

from . import _core
from .errors import InvalidParameterError


def controller_system(ctl: Any, name: Optional[str] = None) -> Any:
    """``ctl`` as a ``control.NonlinearIOSystem`` (see
    :func:`lqgltr.interop.adaptive_controller_to_control`)."""
    if not (isinstance(ctl, _core._AdaptiveController) and hasattr(ctl, "copy")):
        raise InvalidParameterError(f"expected an lqgltr.AdaptiveController, got {type(ctl).__name__}")
    import control

    worker = ctl.copy()  # the private controller each evaluation loads its state into
    p = ctl.p
    single = p == 1
    last: list[Any] = [None]  # ((state bytes, inputs), u, next state) of the last evaluation

    def run(x: Any, inp: Any) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(x, dtype=float)
        inp = np.array(inp, dtype=float).reshape(-1)
        key = (x.tobytes(), inp.tobytes())
        hit = last[0]
        if hit is not None and hit[0] == key:
            return hit[1], hit[2]
        worker.set_state(x)
        u = np.array([worker.step(float(inp[0]), float(inp[1]))]) if single else worker.step(inp[:p], inp[p:])
        out = (key, u, worker.get_state())
        last[0] = out
        return out[1], out[2]

    def updfcn(t: Any, x: Any, inp: Any, params: Any) -> np.ndarray:
        return run(x, inp)[1]

    def outfcn(t: Any, x: Any, inp: Any, params: Any) -> np.ndarray:
        return run(x, inp)[0]

    if single:
        inputs, outputs = ["y", "r"], ["u"]
    else:
        inputs = [f"y[{i}]" for i in range(ctl.p)] + [f"r[{i}]" for i in range(ctl.p)]
        outputs = [f"u[{i}]" for i in range(ctl.p)]
    kw = {} if name is None else {"name": name}
    return control.NonlinearIOSystem(updfcn, outfcn, inputs=inputs, outputs=outputs, states=ctl.state_size,
                                     dt=cast(Any, ctl).config.Ts, **kw)
