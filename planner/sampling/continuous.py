"""Stage 1's candidates as continuous-curvature paths, where the vehicle has a steering rate.

OMPL plans the tractor with Dubins or Reeds-Shepp curves: arcs and lines,
whose joins make the steering jump. Where the vehicle has a steering rate
(:meth:`planner.pipeline.PlanRequest.sharpness`, sigma), each candidate is
converted before the whole chain is verified, and the converted path is what
is verified and returned: every curvature jump between cusps (and, with
``continuous_at_cusps``, at cusps) becomes a clothoid at sigma centred on the
jump, and the closure moves the joins (and bends the arcs a little) so that
each stretch still ends at its cusp and the path at its goal
(:func:`planner.model.clothoids.continuous_path`).

Why a conversion and not a continuous-curvature state space: OMPL 2.0 has
none, and a Python state space would put a Python call in every one of
OMPL's motion checks. Why this conversion and not CC-Dubins between OMPL's
states: a CC-Dubins curve between two states a few metres apart, each with
its own heading, is mostly a different path (a loop where the states are
close and aside), while a centred clothoid keeps every turn's heading change
and moves the path by about ``J w^2 / 24`` (jump ``J``, clothoid length
``w = J / sigma``), centimetres for the presets' rates. Where the centred
clothoids do not fit (an arc shorter than the clothoids a jump needs, a turn
at the curvature limit with no room for them), the stretch's curvature is
refitted as one rate-limited profile with the least change of the path
(:func:`planner.model.clothoids.profile_fit`). A candidate whose
conversion does not close, or whose converted path fails verification, is
repaired like any failed candidate; :meth:`Continuous.conversions` lists the
other conversions of one candidate (profiles from the smoothest to the
closest), for a caller that verifies them in turn before it repairs.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from planner.model.clothoids import PROFILE_ROUGHNESS, continuous_path
from planner.model.path import TractorPath

__all__ = ["Continuous"]


@dataclass(frozen=True)
class Continuous:
    """What stage 1's candidates are converted to: sharpness ``sigma`` (1/m^2), curvature up to ``kappa_max`` (1/m).

    ``across_cusps``: keep the curvature continuous through cusps too.
    """

    sigma: float
    kappa_max: float
    across_cusps: bool = False

    def convert(self, path: TractorPath) -> TractorPath | None:
        """``path`` with continuous curvature within the rate, ending where it ended; None when it does not fit."""
        return continuous_path(path, self.sigma, self.kappa_max, across_cusps=self.across_cusps)

    def conversions(self, path: TractorPath) -> Iterator[TractorPath]:
        """Every conversion of ``path``, to be verified in this order: :meth:`convert`'s (centred clothoids,
        a profile where they do not fit), then one profile per stretch from the smoothest to the closest
        (:data:`planner.model.clothoids.PROFILE_ROUGHNESS`), each made only when asked for; none twice."""
        made: list[TractorPath] = []
        for method, roughness in [("ramps", PROFILE_ROUGHNESS[0])] + [("profile", w) for w in PROFILE_ROUGHNESS]:
            converted = continuous_path(path, self.sigma, self.kappa_max, across_cusps=self.across_cusps,
                                        method=method, roughness=roughness)
            if converted is not None and converted not in made:
                made.append(converted)
                yield converted
