"""Action selection: ε-greedy (Eq. 25), Boltzmann, greedy, and their schedules."""

from deepqsq.explore.schedules import Schedule
from deepqsq.explore.selectors import Boltzmann, EpsilonGreedy, Greedy, Selector, make_selector, select_batch

__all__ = ["Boltzmann", "EpsilonGreedy", "Greedy", "Schedule", "Selector", "make_selector", "select_batch"]
