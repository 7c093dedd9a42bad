"""A flow of your own: the Lamb–Oseen vortex, written as a trajopt flow.

A flow is a frozen dataclass subclassing ``trajopt.flows.Flow``. Its fields are the parameters a
problem file sets; ``param_names`` says which of them the Gramian perturbs and a filter
estimates; ``_velocity(z, *params)`` returns the complex velocity ``u + i v`` at the complex
positions ``z``, with each parameter an array that broadcasts against ``z`` (a batch of
parameter vectors evaluates in one call). ``_jacobian`` is optional: without it trajopt takes a
central difference of ``_velocity``. A ``scalar_velocity(x, y, t, p) -> (u, v)`` staticmethod in
plain ``math`` (see ``trajopt.flows.HollandVortex``) lets ``simulation.engine = "fused"`` score the
flow with a compiled kernel instead of the numpy engine.
"""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from trajopt.flows import Flow


@dataclass(frozen=True)
class LambOseen(Flow):
    """Lamb–Oseen vortex: tangential speed ``Γ/(2πr) (1 − exp(−r²/c²))``.

    Parameters
    ----------
    gamma : float
        Circulation Γ [L²/T].
    core : float
        Core radius c [L]; the speed peaks at about 1.12 c.
    """

    gamma: float = 60.0
    core: float = 18.0
    param_names: ClassVar[tuple[str, ...]] = ("gamma", "core")

    def _velocity(self, z, gamma, core):
        r2 = (z * np.conj(z)).real
        safe = np.where(r2 > 0, r2, 1.0)
        gain = np.where(r2 > 0, gamma / (2 * np.pi * safe) * -np.expm1(-r2 / core**2), gamma / (2 * np.pi * core**2))
        return 1j * z * gain
