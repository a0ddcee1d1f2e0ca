"""LTL → LDGBA → E-LDGBA with Spot, compiled into numpy tables."""

from deepqsq.automata.construct import translate
from deepqsq.automata.eldgba import ELDGBA, frontier_update
from deepqsq.automata.ldgba import LDGBA

__all__ = ["ELDGBA", "LDGBA", "frontier_update", "translate"]
