"""Reference controllers that act on the same observation as the policy.

They read only the ``state`` vector (goal offset in the body frame), so they
run in the env, in evaluation and behind the policy node unchanged.
"""
from __future__ import annotations

import numpy as np


class DriftController:
    """Zero thrust: the vessel drifts with the current."""

    name = "drift"

    def act(self, obs, deterministic: bool = True):
        return np.zeros((len(obs["state"]), 2), dtype=np.float32)


class GoToGoalController:
    """Flow-unaware: steer the heading at the goal, cruise at a fixed duty.

    Heading error e = atan2(goal_y_body, goal_x_body); actions
    ``(cruise - gain e, cruise + gain e)`` clipped to [-1, 1] (more right thrust
    turns left, CCW).
    """

    name = "go_to_goal"

    def __init__(self, cruise: float = 0.25, gain: float = 1.0):
        self.cruise = float(cruise)
        self.gain = float(gain)

    def act(self, obs, deterministic: bool = True):
        s = np.asarray(obs["state"])
        e = np.arctan2(s[:, 1], s[:, 0])
        a = np.stack([self.cruise - self.gain * e, self.cruise + self.gain * e], -1)
        return np.clip(a, -1.0, 1.0).astype(np.float32)
