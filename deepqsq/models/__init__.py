"""Exact MDP models: the array form, explicit-MDP JSON files and PRISM via stormpy."""

from deepqsq.models.mdp import ExplicitMDP

__all__ = ["ExplicitMDP"]
