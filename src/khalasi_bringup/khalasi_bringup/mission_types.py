"""The mission runner's results and its one error type (no ROS, no processes)."""
from __future__ import annotations

from dataclasses import dataclass, field


class MissionError(RuntimeError):
    """A mission could not run to its end (the message says which node and why).

    ``node`` and ``exit_code`` are set when a node died.
    """

    node: str | None = None
    exit_code: int | None = None


#: nodes ``--respawn`` may restart when they die (both keep only a sliding state: the GPR window refills,
#: the policy needs nothing but the latched goal); the clock owner, flow sim and recorder may not
RESPAWNABLE = ("gpr", "policy")


@dataclass
class EpisodeSetup:
    index: int
    seed: int
    start: tuple
    goal: tuple
    t0: float
    yaw: float


@dataclass
class EpisodeResult:
    index: int
    seed: int
    flow: str
    policy: str
    state: str
    reached: bool
    steps: int
    thrust_impulse: float
    electrical: float
    path_length: float
    wall_s: float
    steps_per_s: float
    recorded: dict = field(default_factory=dict)     # topic -> messages in the bag
    expected: dict = field(default_factory=dict)     # topic -> one per pose
    complete: bool = True
    out: str = ""
    bag: str = ""
    picture: str = ""
    setup: dict = field(default_factory=dict)
    node_exit_codes: dict = field(default_factory=dict)
    boat: str = ""                                   # namespace in a fleet ("" = the solo graph)

    def lines(self) -> list[str]:
        why = "reached the goal" if self.reached else f"did not reach the goal: {self.state}"
        short = [f"{t.lstrip('/')} {self.recorded.get(t, 0)}/{n}" for t, n in self.expected.items()]
        return [f"episode {self.index} (seed {self.seed}, {self.flow}, policy {self.policy}): {why}",
                f"  steps {self.steps}, thrust impulse {self.thrust_impulse:.2f} N s, "
                f"electrical {self.electrical:.1f} J, path {self.path_length:.1f} m",
                f"  wall {self.wall_s:.2f} s, {self.steps_per_s:.1f} steps/s",
                f"  messages recorded/published (one per pose): {'all complete' if self.complete else 'MISSING SOME'} ("
                + ", ".join(short) + ")",
                f"  bag: {self.bag}",
                f"  picture: {self.picture}"]
