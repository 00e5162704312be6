"""The main entry points' docstrings are complete by numpydoc's own validator (issue 24, item 9).

``numpydoc.validate.validate`` reads a docstring the way the documentation site's
numpydoc extension does and reports what is missing by code. The checks here are
the ones about content, not style: every parameter documented (PR01), no
parameter documented that the signature lacks (PR02), each one described (PR07),
a Returns section (RT01) with a description (RT03), and a docstring at all (GL08).
"""

from __future__ import annotations

import pytest
from numpydoc.validate import validate  # the test extra installs numpydoc, as the docs extra does

# what a reader of the API reference looks up first: whose parameters must all be there, each described
PARAMETERS = (
    "planner.pipeline.plan",
    "planner.check.verification.verify",
    "planner.chain.kinematics.simulate",
    "planner.check.posecheck.check_pose",
    "planner.analysis.turntest.turn_test",
    "planner.analysis.follow.follow_line",
    "planner.matrices.table.matrix",
    "planner.io.navpath.nav_path_dict",
)
# whose Returns must say what comes back, not just its type
RETURNS = PARAMETERS + (
    "planner.chain.steering.steering_limit",
    "planner.model.vehicle.load_vehicle",
    "planner.io.navpath.load_path_any",
)
PARAMETER_CODES = {"GL08", "PR01", "PR02", "PR07"}
RETURN_CODES = {"GL08", "RT01", "RT03"}


def _errors(name: str, codes: set[str]) -> list[tuple[str, str]]:
    return [(code, message) for code, message in validate(name)["errors"] if code in codes]


@pytest.mark.parametrize("name", PARAMETERS)
def test_every_parameter_is_documented_and_described(name):
    assert _errors(name, PARAMETER_CODES) == []


@pytest.mark.parametrize("name", RETURNS)
def test_returns_has_a_description(name):
    assert _errors(name, RETURN_CODES) == []


def test_the_validator_finds_what_it_is_asked_to():
    """The codes above are the ones numpydoc reports for the gaps (a check that can fail)."""

    def bare(grid, vehicle):
        """Do something.

        Parameters
        ----------
        grid : OccupancyGrid
        extra : int
            Not in the signature.

        Returns
        -------
        int
        """

    bare.__module__ = __name__
    globals()["bare"] = bare
    try:
        found = {code for code, _ in validate(f"{__name__}.bare")["errors"]}
    finally:
        del globals()["bare"]
    assert {"PR01", "PR02", "PR07", "RT03"} <= found
