"""A continuous-state 2-D navigation environment with labelled regions."""

from envs.nav.env import ContinuousNavEnv, ContinuousNavVectorEnv
from envs.nav.world import DEFAULT_REGIONS, NavWorld, Region

__all__ = ["DEFAULT_REGIONS", "ContinuousNavEnv", "ContinuousNavVectorEnv", "NavWorld", "Region"]
