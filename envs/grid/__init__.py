"""Labelled grid worlds with exact models."""

from envs.grid.env import GridWorldEnv, GridWorldVectorEnv
from envs.grid.layout import ACTIONS, GridLayout, grid_model

__all__ = ["ACTIONS", "GridLayout", "GridWorldEnv", "GridWorldVectorEnv", "grid_model"]
