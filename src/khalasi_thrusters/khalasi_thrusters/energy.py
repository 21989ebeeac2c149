"""Energy bookkeeping: the paper's two measures, reported side by side everywhere.

``thrust_impulse`` (the paper's ``E ~ sum(|T_l| + |T_r|)``), in N s:

    E_T = dt * sum_k (|T_l,k| + |T_r,k|)

``electrical`` (the paper's ``V_in^2 dt sum(L_cmd^2 + R_cmd^2)``), in J, with
the motor modelled as a resistance ``R`` driven at signed duty ``d`` (thrust is
proportional to duty, reverse half as strong, see ``vessel.thrust_to_duty``):

    E_el = (V_in^2 / R) * dt * sum_k (d_l,k^2 + d_r,k^2)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .vessel import VesselParams, thrust_to_duty


def step_energy(thrust_left, thrust_right, dt: float, params: VesselParams = VesselParams()):
    """(thrust impulse N s, electrical J) spent in one step; batched."""
    Tl = np.asarray(thrust_left, dtype=np.float64)
    Tr = np.asarray(thrust_right, dtype=np.float64)
    impulse = dt * (np.abs(Tl) + np.abs(Tr))
    dl = thrust_to_duty(Tl, params)
    dr = thrust_to_duty(Tr, params)
    electrical = params.battery_voltage ** 2 / params.motor_resistance * dt * (dl * dl + dr * dr)
    return impulse, electrical


@dataclass
class EnergyMeter:
    """Cumulative energy of a batch of vessels (arrays of shape (B,))."""

    n: int = 1
    params: VesselParams = field(default_factory=VesselParams)
    thrust_impulse: np.ndarray = None
    electrical: np.ndarray = None

    def __post_init__(self):
        self.reset()

    def reset(self, mask=None):
        if mask is None or self.thrust_impulse is None:
            self.thrust_impulse = np.zeros(self.n)
            self.electrical = np.zeros(self.n)
        else:
            self.thrust_impulse[mask] = 0.0
            self.electrical[mask] = 0.0

    def add(self, thrust_left, thrust_right, dt: float):
        """Account one step; returns the per-step (impulse, electrical)."""
        imp, el = step_energy(thrust_left, thrust_right, dt, self.params)
        self.thrust_impulse = self.thrust_impulse + imp
        self.electrical = self.electrical + el
        return imp, el
