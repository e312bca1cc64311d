"""A schedule of the load factor: load, unload and reload a yielding structure (docs/physics.md §13).

A linear bar (k_b) and a yielding cable (k_c, yield strain ε_y, rest length 1) side by side: the closed form of the
tip's displacement follows from the cable's permanent elongation p, which only grows.
"""

from __future__ import annotations

import numpy as np
import pytest

import tensfem as tf
from tensfem.laws import YieldingCable
from tensfem.statics import StaticProblem, trace_schedule

KB, KC, EY = 100.0, 300.0, 0.01


def pair() -> tf.Structure:
    s = tf.Structure([[0.0], [0.0], [1.0]], [[0, 2], [1, 2]], ["bar", "cable"], axial_stiffness=[KB, KC],
                     rest_length=[1, 1], fixed=[[True], [True], [False]])
    return s.with_law(YieldingCable(yield_strain=EY), [1])


def force(u: float, p: float) -> float:
    """The tip force at displacement u with permanent elongation p (the cable taut above p, yielding at u − p = ε_y)."""
    return KB * u + KC * min(max(u - p, 0.0), EY)


def closed_form(loads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Displacements and permanent elongations along a load history (the force is monotone in u: bisect)."""
    p, us, ps = 0.0, [], []
    for P in loads:
        lo, hi = -1.0, 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if force(mid, p) < P else (lo, mid)
        u = 0.5 * (lo + hi)
        p = max(p, u - EY)
        us.append(u)
        ps.append(p)
    return np.array(us), np.array(ps)


def test_load_unload_reload_follows_the_yielding_cable_law():
    P = 10.0
    path = trace_schedule(StaticProblem(pair(), loads={2: [P]}), [0.0, 1.0, 0.5, 1.5], step=0.07)
    assert path.success and path.load_factor[-1] == pytest.approx(1.5)
    u, p = closed_form(path.load_factor * P)
    assert np.abs(path.x[:, 2, 0] - 1.0 - u).max() < 1e-10
    assert np.abs(path.law_state[:, 1] - p).max() < 1e-10
    kinds = [e.kind for e in path.events]
    assert kinds.count("yield") >= 1 and "slack" in kinds and "taut" in kinds
    # unloading, the cable goes slack where the bar alone holds the tip at the permanent elongation: P = k_b p
    permanent = (P - KC * EY) / KB - EY
    slack = next(e for e in path.events if e.kind == "slack")
    assert slack.load_factor == pytest.approx(KB * permanent / P, rel=1e-8)


def test_a_prescribed_displacement_reverses_and_leaves_the_permanent_set():
    s = pair()
    d = 0.07
    pres = np.zeros((3, 1))
    pres[2, 0] = d
    path = trace_schedule(StaticProblem(s, prescribed=pres), [0.0, 1.0, 0.0], step=0.05)
    assert path.success and path.load_factor[-1] == 0.0
    u = path.load_factor * d
    p = d - EY
    # the reaction is the tip's internal force: back to zero displacement the bar is at rest and the cable slack
    back = np.arange(path.n_points) > np.argmax(path.load_factor)
    assert np.allclose(path.reactions[back, 2, 0], [force(x, p) for x in u[back]], rtol=1e-10, atol=1e-10)
    assert path.reactions[-1, 2, 0] == pytest.approx(0.0, abs=1e-10)
    assert path.law_state[-1, 1] == pytest.approx(p, rel=1e-10)


@pytest.mark.parametrize("schedule, pattern", [
    ([1.0, 2.0], r"schedule: must start at 0"),
    ([0.0], r"schedule: must start at 0 and name at least one more"),
    ([0.0, 1.0, 1.0], r"schedule: entry 3 repeats"),
    ([0.0, float("inf")], r"schedule: must hold finite"),
])
def test_bad_schedules_are_refused(schedule, pattern):
    with pytest.raises(tf.ValidationError, match=pattern):
        trace_schedule(StaticProblem(pair(), loads={2: [1.0]}), schedule, step=0.1)


def test_the_hysteresis_scene_ends_with_the_closed_form_permanent_set(tmp_path):
    res = tf.run_scene("tensfem/scenes/cable_hysteresis.toml", out=tmp_path / "h", plots_enabled=False)
    path = res.path
    assert res.summary["success"] and res.summary["load_factor_final"] == pytest.approx(1.5)
    u, p = closed_form(path.load_factor * 10.0)
    assert np.abs(path.x[:, 2, 0] - 1.0 - u).max() < 1e-10 and path.law_state[-1, 1] == pytest.approx(p[-1])


def test_the_progress_callback_gets_the_schedules_load_factor():
    seen: list[float] = []
    trace_schedule(StaticProblem(pair(), loads={2: [10.0]}), [0.0, 1.0, 0.5], step=0.1,
                   progress=lambda k, lam: seen.append(lam))
    assert max(seen) == pytest.approx(1.0) and seen[-1] == pytest.approx(0.5) and min(seen) > 0


def test_an_actuation_schedule_draws_in_lets_out_and_draws_in_again():
    """Two bars in series between held ends, the first one's rest length l̄ (1 − 0.1 λ) along λ = 0 → 1 → 0.4 → 0.8:
    each leg starts from the rest lengths of its first λ, and the force is EA (L − Σ l̄)/Σ l̄ at every point."""
    s = tf.Structure([[0.0], [0.6], [1.0]], [[0, 1], [1, 2]], "bar", axial_stiffness=[50.0, 80.0],
                     fixed=[[True], [False], [True]])
    path = trace_schedule(StaticProblem(s, actuation={0: -0.1}), [0.0, 1.0, 0.4, 0.8], step=0.1)
    assert path.success and path.load_factor[-1] == pytest.approx(0.8)
    rest = s.rest_length[:, None] * np.array([[1.0], [0.0]]) * (1 - 0.1 * path.load_factor) + \
        s.rest_length[:, None] * np.array([[0.0], [1.0]])
    # in series: one force t, each bar stretched by t l̄/EA, the two stretches filling the gap L − Σ l̄
    t = (1.0 - rest.sum(axis=0)) / (rest[0] / 50.0 + rest[1] / 80.0)
    assert np.abs(path.member_force[:, 0] - t).max() < 1e-10 * np.abs(t).max()
    assert np.abs(path.member_force[:, 1] - t).max() < 1e-10 * np.abs(t).max()


def test_a_leg_that_stops_at_its_start_ends_the_schedule_with_its_message():
    """A leg whose start is no equilibrium traces no point: the joined path keeps the legs before it and says why
    (it used to fail on joining the empty leg's arrays)."""
    from tensfem.statics import LoadControl, trace_path
    from tensfem.statics.schedule import _joined

    problem = StaticProblem(pair(), loads={2: [10.0]})
    good = trace_path(problem, LoadControl(0.25), lam_max=1.0)
    off = problem.x0.copy()
    off[2, 0] += 0.05  # not an equilibrium of the next leg
    empty = trace_path(StaticProblem(pair(), loads={2: [-10.0]}, x0=off), LoadControl(0.25), lam_max=1.0)
    assert empty.n_points == 0
    path = _joined([(0.0, 1.0, good), (1.0, 0.0, empty)], [0.0, 1.0, 0.0])
    assert path.n_points == good.n_points and path.status != 0
    assert path.message.startswith("leg 2 of 2 (λ 1 → 0): the start is not an equilibrium")
