"""Action selection: ε-greedy (Eq. 25), Boltzmann, greedy, marked tables, and their schedules."""

from deepqsq.explore.registry import make_selector, register_selector
from deepqsq.explore.schedules import Schedule
from deepqsq.explore.selectors import Boltzmann, EpsilonGreedy, Greedy, Selector, select_batch

__all__ = [
    "Boltzmann",
    "EpsilonGreedy",
    "Greedy",
    "Schedule",
    "Selector",
    "make_selector",
    "register_selector",
    "select_batch",
]
