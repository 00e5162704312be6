import math
import os

import pytest
from hypothesis import HealthCheck, assume, settings
from hypothesis import strategies as st

from planner.errors import VehicleError
from planner.model.vehicle import Body, Tractor, Trailer, Vehicle

# The default run is deterministic: the same examples on every machine and every run, no example
# database. Exploration (new random examples, more of them) comes with the slow runs,
# `python -m pytest -m slow`, or on request: HYPOTHESIS_PROFILE=explore python -m pytest ...
settings.register_profile("default", derandomize=True, database=None, print_blob=True, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("explore", derandomize=False, max_examples=500, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


def pytest_configure(config):
    if config.getoption("markexpr", "").strip() == "slow" and "HYPOTHESIS_PROFILE" not in os.environ:
        settings.load_profile("explore")


@st.composite
def random_vehicles(draw, max_trailers=10, off_axle=None, min_trailers=0):
    """Random but physically sensible chains: on- and off-axle, negative offsets."""
    n = draw(st.integers(min_trailers, max_trailers))
    lengths = st.floats(0.5, 3.0)

    def offset():
        kind = draw(st.sampled_from(["zero", "pos", "neg"] if off_axle is None else
                                    (["pos", "neg"] if off_axle else ["zero"])))
        if kind == "zero":
            return 0.0
        if kind == "pos":
            return draw(st.floats(0.05, 1.2))
        return -draw(st.floats(0.05, 0.4))

    tractor = Tractor(
        body=Body(draw(st.floats(0.3, 2.0)), draw(st.floats(0.1, 0.6)), draw(st.floats(0.4, 1.5))),
        hitch_offset=offset(),
        max_curvature=draw(st.sampled_from([math.inf, 1.0, 2.0])),
    )
    trailers = []
    for k in range(n):
        lf = draw(lengths)
        body = Body(0.3 * lf, draw(st.floats(0.1, 0.4)), draw(st.floats(0.3, 1.0)))
        trailers.append(
            Trailer(
                tongue=lf,
                joint_limit=math.radians(draw(st.floats(25.0, 100.0))),
                body=body,
                hitch_offset=offset() if k < n - 1 else 0.0,
            )
        )
    try:
        return Vehicle(name=f"random-{n}", tractor=tractor, trailers=tuple(trailers))
    except VehicleError:
        # a chain whose non-adjacent bodies overlap when straight cannot exist (issue 10, item 6)
        assume(False)


@pytest.fixture
def auriga():
    from planner.model.vehicle import load_vehicle

    return load_vehicle("auriga-alpha-like")


# ---------------------------------------------------------------- issue 21: every path planned with a steering rate
# "continuity and rate on every path the test suite plans with a steering rate": every successful plan a test makes
# for a vehicle with lock_to_lock_time (smoothing on, as plan() delivers it) is held to the one continuity check
# (planner.smoothing.metrics.continuity); a stepped path fails the test that planned it, unless the test is marked
# stepped_path with the reason (the cases this round's fits and searches do not make continuous yet).
@pytest.fixture(autouse=True)
def _every_rate_limited_plan_is_continuous(request, monkeypatch):
    from planner import pipeline
    from planner.smoothing.metrics import continuity

    if request.node.get_closest_marker("stepped_path") is not None:
        yield
        return
    stepped: list[str] = []
    finish = pipeline._Outcome.finish

    def checked(self, *args, **kwargs):
        result = finish(self, *args, **kwargs)
        plan_request = result.request
        sigma = plan_request.sharpness(result.vehicle) if result.vehicle is not None else None
        if result.ok and sigma is not None and plan_request.smoothing.enabled:
            c = continuity(result.path, sigma, plan_request.continuous_at_cusps)
            if not c.ok:
                stepped.append(f"{result.vehicle.name} {plan_request.start} -> {plan_request.goal}: largest step "
                               f"{c.max_jump:.4f} 1/m, max |dk/ds| {c.max_sharpness:.4f} 1/m^2 (sigma {sigma:.4f})")
        return result

    monkeypatch.setattr(pipeline._Outcome, "finish", checked)
    yield
    assert not stepped, "a plan with a steering rate returned a path with curvature steps: " + "; ".join(stepped)
