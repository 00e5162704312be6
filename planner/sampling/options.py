"""Stage 1's knobs as one value: the OMPL planner, its stopping rules, the attempts and the probe.

:class:`SamplingOptions` is the ``sampling`` group of
:class:`planner.pipeline.PlanRequest` (beside ``verify``, ``search`` and
``goal_tolerance``): it checks its own fields once, when it is made, so that
stage 1 and the schedule between the stages read values that are known good.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from planner.core import validate as val
from planner.errors import ConfigError
from planner.sampling.repair import RepairPolicy

__all__ = ["SamplingOptions"]


@dataclass(frozen=True)
class SamplingOptions:
    """How stage 1 plans the tractor and when it hands over to stage 2 (times in s, lengths in m).

    Attributes
    ----------
    planner : str
        ``bitstar`` (default), ``rrtconnect``, ``rrtstar`` or ``informedrrtstar``
        (OMPL's own spellings too; :func:`planner.plan` resolves the name).
    improve_time : float or None
        How long the first attempt's OMPL run may keep shortening its first
        solution once that solution has passed verification, when stage 1's
        share has room for it (:meth:`planner.core.budget.Budget.improve_window`);
        0 or ``None`` (the default) return the verified first solution as it
        is. With ``max_iterations`` the iterations left improve it instead.
        Off by default: the window was most of a stage-1 plan's time, and
        the smoothing pass every returned path goes through shortens the
        verified path anyway, within its own verification.
    max_iterations : int or None
        Stop each OMPL run on an iteration count instead of time (bit-exact
        reproducibility across machines).
    max_attempts : int
        Planning attempts, the first included.
    tractor_clearance : float
        Margin the tractor's body keeps to obstacles while planning (at least
        the clearance verification requires of the tractor is used).
    stage1_share : float
        Fraction of the time limit stage 1 may use when stage 2 can follow.
    stage1_attempts : int
        Attempts stage 1 makes before handing over to stage 2, when stage 2
        can follow (``max_attempts`` otherwise). Stage 1 also hands over as
        soon as an attempt finds no tractor path.
    probe_expansions : int
        When stage 1's first candidate fails, stage 2 first runs as a probe of
        at most this many expansions before stage 1's repairs go on; 0 turns
        the probe off.
    repair : RepairPolicy
        The constants of the repair rules (:mod:`planner.sampling.repair`).
    """

    planner: str = "bitstar"
    improve_time: float | None = 0.0
    max_iterations: int | None = None
    max_attempts: int = 16
    tractor_clearance: float = 0.1
    stage1_share: float = 0.5
    stage1_attempts: int = 4
    probe_expansions: int = 700
    repair: RepairPolicy = field(default_factory=RepairPolicy)

    def __post_init__(self):
        err, fix = ConfigError, lambda name, value: object.__setattr__(self, name, value)
        val.text(self.planner, "planner", err, max_chars=50, empty=False)
        if self.improve_time is not None:
            fix("improve_time", val.seconds(self.improve_time, "improve_time", err, zero=True))
        if self.max_iterations is not None:
            fix("max_iterations", val.integer(self.max_iterations, "max_iterations", err, low=1,
                                              high=val.LIMITS.max_iterations))
        fix("max_attempts", val.integer(self.max_attempts, "max_attempts", err, low=1, high=val.LIMITS.max_attempts))
        fix("tractor_clearance", val.length(self.tractor_clearance, "tractor_clearance", err, zero=True))
        fix("stage1_share", val.real(self.stage1_share, "stage1_share", err, low=0.0, low_open=True, high=1.0))
        fix("stage1_attempts", val.integer(self.stage1_attempts, "stage1_attempts", err, low=1,
                                           high=val.LIMITS.max_attempts))
        fix("probe_expansions", val.integer(self.probe_expansions, "probe_expansions", err, low=0,
                                            high=val.LIMITS.max_iterations))
        if not isinstance(self.repair, RepairPolicy):
            raise err("repair", self.repair, "must be a RepairPolicy")

    def to_dict(self) -> dict:
        """Every field as a JSON-ready value (the repair policy as its own dict)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "repair"} | {
            "repair": self.repair.to_dict()}
