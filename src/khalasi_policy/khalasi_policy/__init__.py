"""Navigation env, rewards, CNN+SAC training, evaluation and the policy loader."""
import gymnasium as _gym

from .controllers import DriftController, GoToGoalController
from .env import EnvConfig, NavigationCore, NavigationEnv, VectorNavigationEnv
from .evaluation import evaluate_controller, summarize
from .layouts import LAYOUT_NAMES, make_layout
from .policy import Policy, PolicyLoadError, load_policy, save_policy
from .reward import PRESETS as REWARD_PRESETS, RewardConfig, make_reward

ENV_IDS = {
    "Khalasi/SingleCylinder-v0": "single_cylinder",
    "Khalasi/DoubleCylinder-v0": "double_cylinder",
    "Khalasi/OscillatingCylinder-v0": "oscillating_cylinder",
    "Khalasi/DoubleGyre-v0": "double_gyre",
    "Khalasi/QuadGyre-v0": "quad_gyre",
}


def make_env(flow="single_cylinder", **overrides):
    """Entry point of the registered ids: a NavigationEnv on a shipped flow (or a flow object)."""
    from khalasi_flow_sim import make_flow

    if isinstance(flow, str):
        flow = make_flow(flow)
    return NavigationEnv(flow, **overrides)


for _id, _flow in ENV_IDS.items():
    if _id not in _gym.registry:
        _gym.register(id=_id, entry_point="khalasi_policy:make_env", kwargs={"flow": _flow},
                      max_episode_steps=None, disable_env_checker=True)

__all__ = ["DriftController", "ENV_IDS", "EnvConfig", "GoToGoalController", "LAYOUT_NAMES", "NavigationCore",
           "NavigationEnv", "Policy", "PolicyLoadError", "REWARD_PRESETS", "RewardConfig", "VectorNavigationEnv",
           "evaluate_controller", "load_policy", "make_env", "make_layout", "make_reward", "save_policy", "summarize"]
