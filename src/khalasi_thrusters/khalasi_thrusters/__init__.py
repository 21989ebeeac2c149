"""Vessel dynamics, thrusters, energy bookkeeping and episode rules (pure cores)."""
from .energy import EnergyMeter, step_energy
from .episode import COLLIDED, LEFT_DOMAIN, REACHED, RUNNING, STATUS_NAMES, TIMED_OUT, classify
from .vessel import (VesselParams, VesselState, action_to_thrust, sanitize_thrust, step,
                     thrust_for_peak_speed, thrust_to_duty, wrap_angle)

__all__ = ["COLLIDED", "EnergyMeter", "LEFT_DOMAIN", "REACHED", "RUNNING", "STATUS_NAMES", "TIMED_OUT",
           "VesselParams", "VesselState", "action_to_thrust", "classify", "sanitize_thrust", "step",
           "step_energy", "thrust_for_peak_speed", "thrust_to_duty", "wrap_angle"]
