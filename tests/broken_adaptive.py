"""Deliberately broken copies of the adaptive plug-in (tests/adaptive_backend.py): the
conformance kit must catch each with a named check (tests/test_conformance.py)."""
from adaptive_backend import AdaptiveBVP


class AdaptiveRobinFlipped(AdaptiveBVP):
    """The Robin term's sign flipped: fluid flows in at the drained boundary."""
    name = "broken-adaptive-robin"
    robin = -1.0


class AdaptiveOptimistic(AdaptiveBVP):
    """An error estimate 10× too small (a right answer, certified beyond what it is)."""
    name = "broken-adaptive-estimate"

    def estimate(self, answer, check):
        return {k: v / 10.0 for k, v in super().estimate(answer, check).items()}
