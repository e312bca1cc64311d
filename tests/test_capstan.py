"""Capstan friction at a cluster's pulleys (docs/physics.md §15): the return mapping against the Euler–Eytelwein
ratios and an independent root solve, sticking within the bound, slipping back, the frictionless limit, and a
capstan Atwood machine against its closed form with its energy audit closed."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import tensfem as tf
from tensfem.assembly import Assembler
from tensfem.dynamics import Damping, Recorder, TrussModel, simulate
from tensfem.dynamics.drives import Actuator, Motion, Sine, Table, TimedLoad
from tensfem.dynamics.steppers import fused_available
from tensfem.errors import ValidationError
from tensfem.formats.mujoco import mjcf
from tensfem.scene.schema import SceneError
from tensfem.statics import LoadControl, StaticProblem, trace_path, trace_schedule

EA = 100.0
MU = 0.3
G = 9.81


def _over_pulleys(pulleys: list[list[float]], end: list[float], mu: float = MU) -> tf.Structure:
    """A cable from a held anchor at the origin over held pulley nodes to a free end."""
    nodes = np.array([[0.0, 0.0], *pulleys, end])
    n = len(nodes)
    fixed = np.ones((n, 2), dtype=bool)
    fixed[-1] = False
    s = tf.Structure(nodes, [[i, i + 1] for i in range(n - 1)], "cable", axial_stiffness=EA, fixed=fixed,
                     node_mass=1.0)
    return s.with_cluster(list(range(n)), prestrain=0.01, friction=mu)


def _wraps(x: np.ndarray) -> np.ndarray:
    """The angle the cable turns through at each pulley, from the positions alone."""
    d = np.diff(x, axis=0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    return np.arccos(np.clip(np.sum(d[:-1] * d[1:], axis=1), -1.0, 1.0))


def _slipping_tensions(s: tf.Structure, x: np.ndarray, ratios: np.ndarray) -> np.ndarray:
    """Independent of tensfem's return mapping: the tensions τ c_s of cables of rest lengths EA l_s/(EA + τ c_s)
    that share the cluster's rest length, τ by brentq."""
    lengths = np.linalg.norm(np.diff(x, axis=0), axis=1)
    c = np.concatenate([[1.0], np.cumprod(ratios)])
    total = s.rest_length.sum()
    tau = brentq(lambda t: np.sum(EA * lengths / (EA + t * c)) - total, 0.0, 1e3 * EA, xtol=1e-14, rtol=1e-15)
    return np.asarray(tau * c)


def _pulled(x: np.ndarray, by: float) -> np.ndarray:
    """The free end moved ``by`` along its segment."""
    out = x.copy()
    d = out[-1] - out[-2]
    out[-1] += by * d / np.linalg.norm(d)
    return out


def test_a_slipping_pulley_holds_the_capstan_ratio_and_the_clusters_rest_length() -> None:
    s = _over_pulleys([[1.0, 1.0]], [2.0, 0.0])
    asm = Assembler(s)
    x = _pulled(s.nodes, 0.05)
    st = asm.member_state(x)
    ratio = np.exp(MU * _wraps(x))
    assert st.force[1] / st.force[0] == pytest.approx(ratio[0], rel=1e-12)
    assert st.force == pytest.approx(_slipping_tensions(s, x, ratio), rel=1e-10)
    assert st.rest is not None and st.rest.sum() == pytest.approx(s.rest_length.sum(), rel=1e-15)
    assert st.law_state[0] > 0  # rest length slid into the pulled segment
    again = asm.member_state(x, law_state=st.law_state)  # at the bound: the pulley now sticks
    assert np.array_equal(again.law_state, st.law_state) and np.array_equal(again.force, st.force)


def test_a_chain_of_pulleys_slips_at_the_product_of_its_ratios() -> None:
    s = _over_pulleys([[1.0, 1.0], [2.0, 0.2], [3.0, 1.5]], [4.0, 0.0])
    x = _pulled(s.nodes, 0.2)
    st = Assembler(s).member_state(x)
    ratio = np.exp(MU * _wraps(x))
    assert st.force[1:] / st.force[:-1] == pytest.approx(ratio, rel=1e-12)
    assert st.force[-1] / st.force[0] == pytest.approx(np.exp(MU * _wraps(x).sum()), rel=1e-12)
    assert st.force == pytest.approx(_slipping_tensions(s, x, ratio), rel=1e-10)
    assert Assembler(s).dissipated_energy(st).sum() > 0


def test_a_pulley_within_the_bound_sticks_and_each_segment_is_its_own_cable() -> None:
    s = _over_pulleys([[1.0, 1.0]], [2.0, 0.0])
    x = _pulled(s.nodes, 2e-3)
    st = Assembler(s).member_state(x)
    lengths = np.linalg.norm(np.diff(x, axis=0), axis=1)
    assert 1.0 < st.force[1] / st.force[0] < np.exp(MU * _wraps(x)[0])
    assert np.array_equal(st.law_state, np.zeros(2))
    assert st.force == pytest.approx(EA * (lengths - s.rest_length) / s.rest_length, rel=1e-12)


def test_a_pulley_slips_back_when_the_pull_reverses() -> None:
    s = _over_pulleys([[1.0, 1.0]], [2.0, 0.0])
    asm = Assembler(s)
    out = asm.member_state(_pulled(s.nodes, 0.05))
    x = _pulled(s.nodes, -0.005)  # the free end let go past its start: the anchored side now pulls harder
    back = asm.member_state(x, law_state=out.law_state)
    assert back.law_state[0] < out.law_state[0]
    assert back.force[0] / back.force[1] == pytest.approx(np.exp(MU * _wraps(x)[0]), rel=1e-12)
    assert back.law_state[1] > out.law_state[1]  # friction works in both directions


def _struck(mu: float) -> tuple[tf.Structure, np.ndarray]:
    s = _over_pulleys([[1.0, 1.0], [2.0, 0.2]], [3.0, 1.0], mu=mu)
    v0 = np.zeros_like(s.nodes)
    v0[-1] = [0.3, -0.2]
    return s, v0


def test_vanishing_friction_runs_as_the_frictionless_cluster() -> None:
    runs = {}
    for mu in (0.0, 1e-12):
        s, v0 = _struck(mu)
        runs[mu] = simulate(TrussModel(s), s.nodes, v0, 0.5, dt=1e-3, integrator="verlet",
                            record=Recorder(every=50, fields=("x",)))
    assert np.abs(runs[0.0].x - runs[1e-12].x).max() <= 1e-9
    assert 0 <= runs[1e-12].energy[-1, 3] <= 1e-9  # no work dissipated without friction
    assert runs[0.0].energy[-1, 3] == 0.0


def _atwood(light: float, heavy: float, mu: float = 0.2) -> tf.Structure:
    """The capstan Atwood machine of tensfem/scenes/capstan_atwood.toml: two held pulleys that turn the cable
    through π, masses on vertical guides."""
    nodes = [[-0.05, -1.0], [-0.05, 0.0], [0.05, 0.0], [0.05, -1.0]]
    fixed = np.array([[1, 0], [1, 1], [1, 1], [1, 0]], dtype=bool)
    s = tf.Structure(nodes, [[0, 1], [1, 2], [2, 3]], "cable", axial_stiffness=1e5, node_mass=[light, 0, 0, heavy],
                     fixed=fixed)
    return s.with_cluster([0, 1, 2, 3], prestrain=1e-4, friction=mu)


def test_a_capstan_atwood_machine_runs_at_its_closed_form_acceleration() -> None:
    s = _atwood(1.0, 3.0)
    m = TrussModel(s, gravity=[0.0, -G])
    tr = simulate(m, s.nodes, None, 0.5, dt=2.5e-4, integrator="verlet",
                  record=Recorder(every=40, fields=("x", "law_state")))
    e = np.exp(0.2 * np.pi)
    a = G * (3.0 - e) / (3.0 + e)
    late = tr.t >= 0.1  # past the first elastic transient
    fit = np.polyfit(tr.t[late], tr.x[late, 3, 1], 2)
    assert -2 * fit[0] == pytest.approx(a, rel=2e-4)
    for x, ls in zip(tr.x[late], tr.law_states[late], strict=True):
        t = m.member_state(x, ls).force
        assert t[2] / t[0] == pytest.approx(e, rel=1e-9)
    # the audit: kinetic + stored + dissipated − work of gravity stays where it started
    total, dissipated = tr.energy[:, 2], tr.energy[-1, 3]
    assert dissipated > 1.0 and np.abs(total - total[0]).max() <= 1e-3 * dissipated


def test_a_light_enough_imbalance_sticks() -> None:
    s = _atwood(1.0, 1.5)  # 1.5 < e^(0.2π) = 1.87: friction holds it
    tr = simulate(TrussModel(s, gravity=[0.0, -G]), s.nodes, None, 0.5, dt=2.5e-4, integrator="verlet",
                  record=Recorder(every=40, fields=("x",)))
    assert np.abs(tr.x[:, 3, 1] - s.nodes[3, 1]).max() <= 1e-3  # the elastic settling only


def _reeled(heavy: float, factor: Table, damping: float, mu: float = 0.2) -> tuple[TrussModel, tf.Structure]:
    """The capstan Atwood machine with a winch in its first segment (the light mass's): that segment's rest
    length follows ``factor``, under gravity and mass damping α = ``damping``."""
    s = _atwood(1.0, heavy, mu)
    return TrussModel(s, gravity=[0.0, -G], damping=Damping(mass=damping), actuators=[Actuator([0], factor)]), s


def test_a_segment_reeled_in_over_a_sticking_pulley_lifts_its_mass_by_what_its_rest_length_lost() -> None:
    """Stuck, nothing slides through the pulleys: the light mass rises by the 1 % its segment's rest length loses,
    stretched by its weight, 0.01 l̄⁰ (1 + m g/EA), and the heavy one stays; the audit books the winch's work."""
    ramp = np.linspace(0.0, 1.0, 51)  # smoothly (1 − cos), so that the winch's jerks do not make it slip
    t_ramp = np.concatenate([[0.0], 1.0 + 0.5 * ramp, [3.0]])
    phi = np.concatenate([[1.0], 1.0 - 0.005 * (1.0 - np.cos(np.pi * ramp)), [0.99]])
    model, s = _reeled(1.5, Table(t_ramp, phi), 20.0, mu=0.5)
    tr = simulate(model, s.nodes, None, 3.0, dt=2.5e-4, integrator="verlet",
                  record=Recorder(every=100, fields=("x", "law_state")))
    before, after = int(np.argmin(np.abs(tr.t - 0.95))), -1  # settled from the start, and at the end
    rise = tr.x[after, 0, 1] - tr.x[before, 0, 1]
    assert rise == pytest.approx(0.01 * s.rest_length[0] * (1 + 1.0 * G / 1e5), rel=1e-6)
    assert abs(tr.x[after, 3, 1] - tr.x[before, 3, 1]) < 1e-7  # (what is left of the first settling)
    assert np.array_equal(tr.law_states[after][:2], tr.law_states[before][:2])  # nothing slid
    total, work = tr.energy[:, 2], tr.energy[:, 8]
    # (the table's knots split the drives' work, docs/physics.md §13; the plain trapezoid failed this bound)
    assert abs(work[-1]) > 0.05 and np.abs(total - total[0]).max() <= 1e-5 * abs(work[-1])


def test_a_segment_reeled_in_and_out_while_its_cable_slips_closes_the_audit() -> None:
    """Slipping: what the winch puts in, friction and damping take out, and the stored energy is the segments' at
    their slid rest lengths. The audit's error then shrinks with the step, at first order (the slip's kinks); by
    the unslid rest lengths (as before the actuated rest lengths took the slid ones) it stalled near 2e-3 of the
    dissipated energy."""
    errors = []
    for dt in (1e-4, 5e-5):
        model, s = _reeled(3.0, Table([0.0, 0.1, 0.2, 0.3, 0.4], [1.0, 0.995, 1.0, 0.995, 1.0]), 2.0)
        tr = simulate(model, s.nodes, None, 0.4, dt=dt, integrator="verlet", record=Recorder(every=100, fields=("x",)))
        total, dissipated = tr.energy[:, 2], tr.energy[:, 3]
        assert dissipated[-1] > 1.0 and np.abs(tr.energy[:, 8]).max() > 0.01  # it slipped; the winch worked
        errors.append(np.abs(total - total[0]).max() / dissipated[-1])
    assert errors[1] < 4e-4 and errors[0] / errors[1] > 1.5


def _sprung(heavy: float) -> tf.Structure:
    """The capstan Atwood machine with a cable from the heavy mass to an anchor below, at its rest length (it goes
    slack and taut; a member outside the cluster, to carry a dashpot)."""
    s = _atwood(1.0, heavy)
    return tf.Structure(np.vstack([s.nodes, [[0.05, -1.5]]]), np.vstack([s.members, [[3, 4]]]),
                        "cable", axial_stiffness=[1e5] * 3 + [20.0], rest_length=[*s.rest_length, 0.5],
                        node_mass=[1.0, 0, 0, heavy, 0], fixed=np.vstack([s.fixed, [[True, True]]])
                        ).with_cluster([0, 1, 2, 3], prestrain=1e-4, friction=0.2)


@pytest.mark.skipif(not fused_available(), reason="numba (tensfem[fast]) not installed")
@pytest.mark.parametrize("heavy,devices", [(3.0, ""), (1.5, ""), (3.0, "ground"), (3.0, "members")],
                         ids=["slips", "sticks", "damped, on a ground with friction", "a dashpot beside"])
def test_the_fused_kernel_runs_pulleys_with_friction_with_the_numpy_steppers_bits(heavy: float, devices: str
                                                                                  ) -> None:
    """The kernel integrates, the numpy Capstan maps the pulleys' return at each force evaluation in between (and
    the kernel's velocity stages, mass damping, the ground's friction and a dashpot outside the cluster, run one in
    each of the step's calls)."""
    s = _sprung(heavy) if devices == "members" else _atwood(1.0, heavy)
    kw: dict[str, object] = {
        "": {}, "ground": dict(damping=tf.dynamics.Damping(mass=2.0),
                               ground=tf.dynamics.Ground(point=[0.0, -1.0005], normal=[0.0, 1.0], stiffness=1e5,
                                                         friction=0.5)),
        "members": dict(damping=tf.dynamics.Damping(members=[0.0, 0.0, 0.0, 3.0]))}[devices]
    runs = [simulate(TrussModel(s, gravity=[0.0, -G], **kw), s.nodes, None, 0.05, dt=2.5e-4, integrator="verlet",
                     backend=b, record=Recorder(every=20, fields=("x", "v", "law_state"))) for b in ("numpy", "numba")]
    assert runs[1].backend == "numba" and runs[0].n_force == runs[1].n_force
    for f in ("x", "v", "law_states", "energy"):
        assert np.array_equal(getattr(runs[0], f), getattr(runs[1], f)), f
    work = runs[0].law_states[-1][2]  # what friction dissipated: along the slip, or in the first settling only
    assert work > 1e-2 if heavy > 2 else work < 1e-3


@pytest.mark.skipif(not fused_available(), reason="numba (tensfem[fast]) not installed")
@pytest.mark.parametrize("drive", ["winch", "load", "motion", "winch, a dashpot beside"])
def test_the_fused_kernel_drives_pulleys_with_friction_with_the_numpy_steppers_bits(drive: str) -> None:
    """A winch in a segment (an actuator by a table, reeling in while the cable slips; beside an actuated spring
    with a dashpot), a load history on the heavy mass, the light one moved by a table: the kernel hands over at the
    evaluation's actuated rest lengths, and the drives' work is the numpy stepper's, integrated between the
    kernel's calls (the same bits, the audit included)."""
    reel = Table([0.0, 0.1, 0.2, 0.3, 0.4], [1.0, 0.995, 1.0, 0.995, 1.0])
    if drive == "winch":
        model, s = _reeled(3.0, reel, 2.0)
    elif drive.startswith("winch"):  # the closing velocity stage takes the actuated cable's slackness of its time
        s = _sprung(3.0)
        model = TrussModel(s, gravity=[0.0, -G], damping=Damping(mass=2.0, members=[0.0, 0.0, 0.0, 3.0]),
                           actuators=[Actuator([0, 3], reel)])
    else:
        s = _atwood(1.0, 3.0)
        pattern = np.zeros((4, 2))
        pattern[3 if drive == "load" else 0, 1] = -5.0 if drive == "load" else 0.5  # on the heavy mass; the light
        kw = (dict(timed_loads=[TimedLoad(pattern, Sine(1.0, 20.0))]) if drive == "load" else
              dict(motions=[Motion(pattern, reel)]))
        model = TrussModel(s, gravity=[0.0, -G], damping=Damping(mass=2.0), **kw)  # type: ignore[arg-type]
    runs = [simulate(model, s.nodes, None, 0.4, dt=2.5e-4, integrator="verlet", backend=b,
                     record=Recorder(every=200, fields=("x", "v", "law_state"))) for b in ("numpy", "numba")]
    assert runs[1].backend == "numba"
    for f in ("x", "v", "law_states", "energy"):
        assert np.array_equal(getattr(runs[0], f), getattr(runs[1], f)), f
    e = runs[0].energy
    assert runs[0].law_states[-1][2] > 1e-2 and np.abs(e[:, 8]).max() > 1e-3  # it slipped; the drive worked


@pytest.mark.skipif(not fused_available(), reason="numba (tensfem[fast]) not installed")
def test_the_compiled_return_mapping_gives_the_interpreted_bits() -> None:
    """clusters.slide_chain, interpreted and compiled by numba (clusters.compiled_slide_chain): the same bits, on
    random chains that stick, slip forward and back in runs, and go slack."""
    from tensfem import clusters

    compiled = clusters.compiled_slide_chain()
    assert compiled is not None
    rng = np.random.default_rng(11)
    modes = np.zeros(3, dtype=int)
    for _ in range(300):
        S = int(rng.integers(2, 14))
        length = 1.0 + 0.2 * rng.random(S)
        rest0 = length * (1.0 - 0.03 * rng.random(S) + 0.004)  # a few segments start slack
        bound = 0.4 * np.pi * rng.random(S - 1)
        args = (length, rest0, length - rest0, 1e3, bound, np.exp(bound) * (1.0 + clusters.CONE_RTOL),
                2e-3 * rng.standard_normal(S - 1))
        mine, its = clusters.slide_chain(*args), compiled(*args)
        for a, b in zip(mine, its, strict=True):
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
        modes += np.bincount(mine[1] + 1, minlength=3)
        lbar = rest0 - np.append(mine[0], 0.0) + np.insert(mine[0], 0, 0.0)
        assert lbar.sum() == pytest.approx(rest0.sum(), rel=1e-14)  # the chain keeps its rest length
    assert modes.min() > 100  # pulleys slipped back, stuck and slipped forward


@pytest.mark.skipif(not fused_available(), reason="numba (tensfem[fast]) not installed")
def test_the_compiled_open_chains_give_the_interpreted_bits() -> None:
    """clusters.slide_open_chains (every open cluster's return mapping in one call), interpreted and compiled: the
    same bits in every array it writes, on random sets of chains (a subset of them settled, the others untouched)
    whose pulleys stick, slip both ways and go slack."""
    from tensfem import clusters

    compiled = clusters.compiled_chain_functions()
    assert compiled is not None
    rng = np.random.default_rng(5)
    modes = np.zeros(3, dtype=int)
    for _ in range(60):
        sizes = rng.integers(2, 9, int(rng.integers(1, 6)))
        start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        n = int(start[-1]) + 3  # members beyond the clusters' stay as they are
        members = rng.permutation(n)[:start[-1]].astype(np.int64)
        bound = 0.4 * np.pi * rng.random(int(start[-1]) - sizes.size)
        ratio = np.exp(bound) * (1.0 + clusters.CONE_RTOL)
        length = 1.0 + 0.2 * rng.random(n)
        rest = length * (1.0 - 0.03 * rng.random(n) + 0.004)
        state = 2e-3 * rng.standard_normal(n)
        ea = 1e3 * (1.0 + rng.random(sizes.size))
        todo = np.flatnonzero(rng.random(sizes.size) < 0.8).astype(np.int64)
        out = []
        for fn in (clusters.slide_open_chains, compiled["slide_open_chains"]):
            arrays = (length - rest, rest.copy(), state.copy(), np.zeros(members.size - sizes.size, dtype=np.int64),
                      np.zeros(members.size - sizes.size, dtype=bool))
            fn(todo, start, members, ea, bound, ratio, length, *arrays)
            out.append(arrays)
        for a, b in zip(*out, strict=True):
            assert a.tobytes() == b.tobytes()
        modes += np.bincount(out[0][3] + 1, minlength=3)
        untouched = np.setdiff1d(np.arange(n), np.concatenate([members[start[c]:start[c + 1]] for c in todo] + [[]]))
        assert np.array_equal(out[0][1][untouched], rest[untouched])
    assert modes.min() > 50  # pulleys slipped back, stuck and slipped forward


@pytest.mark.skipif(not fused_available(), reason="numba (tensfem[fast]) not installed")
def test_a_run_whose_return_mapping_turns_compiled_midway_keeps_its_bits(monkeypatch: pytest.MonkeyPatch) -> None:
    """clusters.COMPILE_AFTER: the run switches from the interpreted to the compiled mapping after that many calls,
    and its trajectory is the interpreted run's, bit for bit."""
    from tensfem import clusters

    s = _atwood(1.0, 3.0)

    def run() -> tf.dynamics.Trajectory:
        return simulate(TrussModel(s, gravity=[0.0, -G]), s.nodes, None, 0.05, dt=2.5e-4, integrator="verlet",
                        backend="numpy", record=Recorder(every=20, fields=("x", "v", "law_state")))

    monkeypatch.setattr(clusters._Runs, "compiled", None)
    monkeypatch.setattr(clusters, "COMPILE_AFTER", 10 ** 9)
    interpreted = run()
    assert clusters._Runs.compiled is None
    monkeypatch.setattr(clusters._Runs, "calls", 0)
    monkeypatch.setattr(clusters, "COMPILE_AFTER", 50)
    switched = run()
    assert clusters._Runs.compiled is not None and clusters._Runs.compiled["slide_chain"] is not clusters.slide_chain
    for f in ("x", "v", "law_states", "energy"):
        assert np.array_equal(getattr(interpreted, f), getattr(switched, f)), f
    assert interpreted.law_states[-1][2] > 1e-2  # it slipped


@pytest.mark.skipif(not fused_available(), reason="numba (tensfem[fast]) not installed")
def test_auto_takes_the_kernel_for_pulleys_with_friction_from_a_size_on(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from tensfem.dynamics import steppers

    s = _atwood(1.0, 3.0)

    def backend() -> str:
        return simulate(TrussModel(s, gravity=[0.0, -G]), s.nodes, None, 2.5e-3, dt=2.5e-4,
                        integrator="verlet").backend

    assert backend() == "numpy"  # three members: two kernel calls a step do not pay
    monkeypatch.setattr(steppers, "AUTO_PULLEYS_MIN_MEMBERS", 3)
    assert backend() == "numba"


def test_pulleys_with_friction_refuse_what_they_cannot_run(tmp_path) -> None:  # type: ignore[no-untyped-def]
    s = _atwood(1.0, 3.0)
    with pytest.raises(ValidationError, match="drifts backwards"):
        simulate(TrussModel(s), s.nodes, None, 0.01, integrator="pefrl")
    with pytest.raises(ValidationError, match="history"):
        tf.statics.relax(s)
    with pytest.raises(ValidationError, match="cable law"):
        tf.Structure([[0, 0], [1, 0], [2, 0.5]], [[0, 1], [1, 2]], "cable", axial_stiffness=1.0,
                     laws=[tf.laws.LinearElastic()]).with_cluster([0, 1, 2], friction=0.1)
    with pytest.raises(ValidationError, match="MuJoCo"):
        mjcf(s)


def test_the_capstan_scenes_run(tmp_path) -> None:  # type: ignore[no-untyped-def]
    res = tf.run_scene("tensfem/scenes/capstan_atwood.toml", out=tmp_path / "a", plots_enabled=False)
    assert res.summary["success"] and res.summary["dissipated_J"] > 1.0
    haul = tf.run_scene("tensfem/scenes/capstan_haul.toml", out=tmp_path / "h", plots_enabled=False)
    assert haul.summary["success"] and haul.path.law_state is not None and haul.path.law_state[-1, 1] > 0
    belt = tf.run_scene("tensfem/scenes/belt_haul.toml", out=tmp_path / "b", plots_enabled=False)
    assert belt.summary["success"] and belt.path.law_state is not None and belt.path.law_state[-1, 4] > 0
    reel = tf.run_scene("tensfem/scenes/capstan_reel.toml", out=tmp_path / "r", plots_enabled=False)
    end = reel.path.x[:, 2, 0] - 1.0  # reeled in, held, paid out: back where it started, slack
    assert reel.summary["success"] and end.min() < -0.06 and abs(end[-1]) < 1e-9 and reel.path.iterations.max() <= 4
    text = open("tensfem/scenes/capstan_atwood.toml").read()
    (tmp_path / "s.toml").write_text(text.replace('friction = 0.2', 'friction = -0.2'))
    with pytest.raises(SceneError, match="friction"):
        tf.run_scene(str(tmp_path / "s.toml"), out=tmp_path / "s", plots_enabled=False)


def test_a_winch_between_two_pulleys_hauls_the_light_side_in_and_pays_the_heavy_side_out(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """scenes/capstan_winch.toml: drawn in, the middle segment slips through the first pulley at e^(μπ/2) times
    the light mass's weight, and the light mass rises by what slid; paid out, it slips through the second pulley
    at the heavy mass's weight over e^(μπ/2), and the heavy mass goes down. Each end state in closed form, from
    the cable's rest length and those two tensions alone (quasi-static: the winch starts and stops smoothly)."""
    res = tf.run_scene("tensfem/scenes/capstan_winch.toml", out=tmp_path / "w", plots_enabled=False)
    tr = res.trajectory
    assert res.summary["success"] and res.summary["energy_drift"] < 1e-6 and tr is not None and tr.x is not None
    r, ea, pre = np.exp(0.5 * np.pi / 2), 1e5, 1e-4
    light, heavy = 1.0 * G, 1.5 * G
    rest = np.array([1.0, 0.1, 1.0]) / (1 + pre)  # the cluster's prestrain, on every segment
    middle_in = 0.1 / (1 + r * light / ea)  # the middle segment's rest length as it slips in, at 0.8 of its own
    slid = middle_in - 0.8 * rest[1]  # what came through the first pulley
    hauled = int(np.argmin(np.abs(tr.t - 2.0)))
    for i in (hauled, -1):  # hauled in; the light side then sticks
        assert tr.x[i, 0, 1] == pytest.approx(-(rest[0] - slid) * (1 + light / ea), abs=1e-6)
    assert tr.x[hauled, 3, 1] == pytest.approx(-rest[2] * (1 + heavy / ea), abs=1e-6)  # the second pulley held
    middle_out = 0.1 / (1 + heavy / r / ea)  # paid out to its own rest length, slipping out at the second pulley
    third = rest.sum() - (rest[0] - slid) - middle_out
    assert tr.x[-1, 3, 1] == pytest.approx(-third * (1 + heavy / ea), abs=1e-6)
    assert tr.x[-1, 0, 1] - tr.x[0, 0, 1] > 0.019 and tr.x[-1, 3, 1] - tr.x[0, 3, 1] < -0.019  # a ratchet


# ---------------------------------------------------------------------------- statics
def _hauled(mu: float = MU) -> tf.Structure:
    """A cable from a held anchor up to a held pulley and across to an end on a rail (y held), which a linear
    spring behind it holds: the cable turns through π/2 there, whatever the end's place."""
    X = np.array([[0.0, -1.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    s = tf.Structure(X, [[0, 1], [1, 2], [2, 3]], ["cable", "cable", "bar"], axial_stiffness=EA,
                     fixed=[[1, 1], [1, 1], [0, 1], [1, 1]])
    return s.with_cluster([0, 1, 2], friction=mu)


HAUL = {2: [3.0, 0.0]}  # N, away from the pulley
E_HALF = float(np.exp(MU * np.pi / 2))


def test_the_slipping_tangent_passes_the_taylor_test_and_is_not_symmetric() -> None:
    s = _over_pulleys([[1.0, 1.0], [2.0, 0.2], [3.0, 1.5]], [4.0, 0.0])
    s = s.replace(fixed=np.r_[[[True, True]], np.zeros((4, 2), dtype=bool)])  # the pulleys move too
    asm = Assembler(s)
    x = _pulled(s.nodes, 0.2)
    st = asm.member_state(x)
    assert st.slips and list(st.slips[0].members) == [0, 1, 2, 3]  # every pulley slips
    K = asm.tangent_stiffness(x, state=st).toarray()
    dx = np.random.default_rng(1).standard_normal(x.shape)
    f0 = asm.internal_force(x, st).ravel()
    rem = [np.linalg.norm(asm.internal_force(x + h * dx, asm.member_state(x + h * dx)).ravel() - f0
                          - h * K @ dx.ravel()) for h in (1e-4, 1e-5)]
    assert 80 < rem[0] / rem[1] < 120  # second order: the angles' derivatives included
    assert np.abs(K - K.T).max() > 1.0


def test_a_hauled_cable_slips_at_the_capstan_ratio_in_statics_at_newtons_rate() -> None:
    path = trace_path(StaticProblem(_hauled(), loads=HAUL), LoadControl(0.1), lam_max=1.0)
    assert path.success and path.iterations[1:].max() <= 3  # the consistent tangent
    t = path.member_force[1:]
    assert t[:, 1] / t[:, 0] == pytest.approx(np.full(len(t), E_HALF), rel=1e-10)
    assert path.lowest_eigenvalue.size == 0 and "no stability analysis" in path.message  # no inertia here
    assert path.law_state is not None and path.law_state[-1, 1] > 0  # friction worked


def test_a_cable_drawn_in_at_its_anchor_slips_through_the_pulley_against_the_closed_form_at_newtons_rate() -> None:
    """Actuation as the path's control parameter: the anchor's segment (held ends) drawn in by 10 %, the cable
    slips through the pulley at once (the other side is slack to begin with) and pulls its end along the rail
    against the spring: t₀ = e^(μπ/2) t₁ and t₁ = k δ, the end moved by δ, with the run's rest length
    l̄⁰₀ (1 − 0.1 λ) + l̄⁰₁ = Σ EA l_s/(EA + t_s), solved here by brentq; the load derivative of the slipping run
    (∂τ/∂λ) keeps Newton at its rate. Then let out again, the pulley sticks and slips back."""
    s = _hauled()
    path = trace_path(StaticProblem(s, actuation={0: -0.1}), LoadControl(0.1), lam_max=1.0)
    assert path.success and path.iterations[1:].max() <= 4
    for lam, x, t in zip(path.load_factor[1:], path.x[1:], path.member_force[1:], strict=True):
        total = s.rest_length[0] * (1 - 0.1 * lam) + s.rest_length[1]

        def gap(d: float, total: float = total) -> float:  # the end moved by d; the spring k = EA/1 m carries t₁
            t1 = EA * d
            return EA / (EA + E_HALF * t1) + EA * (1 - d) / (EA + t1) - total

        d = brentq(gap, 0.0, 0.5, xtol=1e-15, rtol=1e-15)
        assert 1.0 - x[2, 0] == pytest.approx(d, rel=1e-9)
        assert t[0] / t[1] == pytest.approx(E_HALF, rel=1e-10)
    back = trace_schedule(StaticProblem(s, actuation={0: -0.1}), [0.0, 1.0, 0.0], 0.1)
    assert back.success and back.iterations[1:].max() <= 4
    top = int(np.argmax(back.load_factor))
    end, t = back.x[top:, 2, 0] - back.x[top, 2, 0], back.member_force[top:]
    stuck, slipping = np.flatnonzero(np.abs(end) < 1e-12), np.flatnonzero((end > 1e-9) & (t[:, 1] > 0))
    assert stuck.size >= 3 and slipping.size >= 3 and stuck.max() < slipping.min()  # first held, then back
    assert t[slipping, 0] / t[slipping, 1] == pytest.approx(np.full(slipping.size, 1 / E_HALF), rel=1e-10)
    assert np.abs(back.x[-1] - s.nodes).max() < 1e-9  # all of it slid back: slack where it started


def test_unloaded_the_cable_sticks_then_slips_back_at_the_reversed_ratio() -> None:
    path = trace_schedule(StaticProblem(_hauled(), loads=HAUL), [0.0, 1.0, 0.0], 0.1)
    assert path.success and path.law_state is not None
    lam, t, work = path.load_factor, path.member_force, path.law_state[:, 1]
    top = int(np.argmax(lam))
    down = np.arange(top + 1, lam.size - 1)
    stuck = down[t[down, 0] == t[top, 0]]  # the anchored segment keeps its tension while the pulley holds
    back = down[t[down, 0] < t[top, 0]]
    assert stuck.size >= 2 and back.size >= 2 and stuck.max() < back.min()
    assert np.all(t[stuck, 1] / t[stuck, 0] < E_HALF) and np.all(t[stuck, 0] / t[stuck, 1] < E_HALF)
    assert t[back, 0] / t[back, 1] == pytest.approx(np.full(back.size, E_HALF), rel=1e-10)
    assert np.all(work[stuck] == work[top]) and np.all(np.diff(work[back]) > 0)  # friction works both ways


def test_sticking_clusters_taken_together_give_each_clusters_own_bits(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Capstan.apply settles the clusters that stick at every pulley in one vectorised pass; the others, and every
    cluster when that pass is switched off, go through the return mapping one by one: the same bits either way."""
    from tensfem.builders.strip2d import strip2d
    from tensfem.clusters import STICK_TOGETHER, Capstan

    rng = np.random.default_rng(11)
    st = strip2d(2, 6).structure
    used: set[int] = set()
    chosen = []  # pairs of cables through a shared node, no cable in two
    for node in range(st.n_nodes):
        pair = [m for m in np.flatnonzero(st.is_cable & (st.members == node).any(axis=1)) if m not in used][:2]
        if len(pair) == 2 and len(chosen) < 6:
            used.update(int(m) for m in pair)
            chosen.append(np.array(pair))
    s = st.replace(clusters=chosen, cluster_friction=[0.1] * len(chosen))
    asm = Assembler(s)
    cap = asm.capstan
    assert cap is not None and len(cap.paths) >= STICK_TOGETHER  # (the vectorised pass runs)
    cases = []
    for _ in range(60):
        x = s.nodes + rng.normal(scale=rng.choice([1e-5, 1e-3]), size=s.nodes.shape)  # sticking, or slipping
        state = asm.initial_law_state
        for p in cap.paths:
            state[p[:-1]] = rng.normal(scale=1e-4, size=p.size - 1)
        length, direction = tf.members.kinematics(x, s.members)
        cases.append((length, direction, length - s.rest_length, s.rest_length, state))
    fast = [cap.apply(*c) for c in cases]
    monkeypatch.setattr(Capstan, "_stick", lambda self, *a: np.zeros(len(self.paths), dtype=bool))
    slow = [cap.apply(*c) for c in cases]
    for f, w in zip(fast, slow, strict=True):
        for a, b in zip(f[:3], w[:3], strict=True):
            assert np.array_equal(a, b)
        assert len(f[3]) == len(w[3])
    slipped = [len(f[3]) > 0 for f in fast]
    assert any(slipped) and not all(slipped)  # both kinds of case were drawn


def _belt(mu: float = MU) -> tf.Structure:
    """A closed loop (a belt) round five nodes: every node a pulley with friction, the last one free."""
    nodes = np.array([[0.0, 0.0], [2.0, -0.3], [3.0, 1.0], [1.5, 2.0], [-0.5, 1.2]])
    fixed = np.ones((5, 2), dtype=bool)
    fixed[4] = False
    s = tf.Structure(nodes, [[i, (i + 1) % 5] for i in range(5)], "cable", axial_stiffness=EA, fixed=fixed,
                     node_mass=1.0)
    return s.with_cluster([0, 1, 2, 3, 4, 0], prestrain=0.01, friction=mu)


def _loop_wraps(x: np.ndarray) -> np.ndarray:
    """The angle the belt turns through at each of its pulleys 1, 2, 3, 4, 0 (after segments 0..4)."""
    d = np.roll(x, -1, axis=0) - x
    d /= np.linalg.norm(d, axis=1)[:, None]
    return np.arccos(np.clip(np.sum(d * np.roll(d, -1, axis=0), axis=1), -1.0, 1.0))


def test_a_belt_slips_at_its_capstan_ratios_and_holds_at_one_pulley_at_least() -> None:
    s = _belt()
    asm = Assembler(s)
    x = s.nodes.copy()
    x[4] += [-0.3, 0.1]  # the free pulley pulled out: the segments beside it stretch, the far ones follow
    st = asm.member_state(x)
    t = st.force
    assert st.rest is not None and st.rest.sum() == pytest.approx(s.rest_length.sum(), rel=1e-15)
    ratio = t[np.r_[1:5, 0]] / t  # across the pulley after each segment
    bound = np.exp(MU * _loop_wraps(x))
    slipping = np.isclose(np.maximum(ratio, 1 / ratio), bound, rtol=1e-9)
    assert slipping.any() and not slipping.all()  # it slips, not all the way round
    assert np.all(np.maximum(ratio, 1 / ratio) <= bound * (1 + 1e-9))  # within the cone everywhere
    # between two pulleys that hold, a run of segments keeps its rest length (they started unslid)
    held = np.flatnonzero(~slipping)  # pulley j follows segment j
    for a, b in zip(held, np.roll(held, -1), strict=True):
        run = (np.arange(a + 1, a + 1 + (b - a) % 5 if b != a else a + 6) % 5)
        assert st.rest[run].sum() == pytest.approx(s.rest_length[run].sum(), rel=1e-13)
    assert st.law_state[s.clusters[0][-1]] >= 0  # the work slot (the gauge keeps the closing pulley's slide 0)
    again = asm.member_state(x, law_state=st.law_state)  # from the state it reached: it holds there
    assert np.allclose(again.force, t, rtol=1e-12) and again.law_state[s.clusters[0][-1]] == pytest.approx(
        st.law_state[s.clusters[0][-1]], abs=1e-15)


def test_a_belt_with_vanishing_friction_is_the_frictionless_loop() -> None:
    x = _belt().nodes.copy()
    x[4] += [-0.3, 0.1]
    free = Assembler(_belt(0.0)).member_state(x).force
    assert np.ptp(free) <= 1e-12 * free.max()  # one tension round the loop
    assert Assembler(_belt(1e-12)).member_state(x).force == pytest.approx(free, rel=1e-9)


def test_the_belts_slipping_tangent_passes_the_taylor_test() -> None:
    s = _belt()
    s = s.replace(fixed=np.r_[np.ones((1, 2), dtype=bool), np.zeros((4, 2), dtype=bool)])  # the pulleys move too
    asm = Assembler(s)
    x = s.nodes.copy()
    x[4] += [-0.3, 0.1]
    st = asm.member_state(x)
    assert st.slips
    K = asm.tangent_stiffness(x, state=st).toarray()
    dx = np.random.default_rng(2).standard_normal(x.shape)
    f0 = asm.internal_force(x, st).ravel()
    rem = [np.linalg.norm(asm.internal_force(x + h * dx, asm.member_state(x + h * dx)).ravel() - f0
                          - h * K @ dx.ravel()) for h in (1e-4, 1e-5)]
    assert 80 < rem[0] / rem[1] < 120


def test_a_struck_belt_closes_its_energy_audit_on_both_backends() -> None:
    s = _belt()
    v0 = np.zeros_like(s.nodes)
    v0[4] = [-1.0, 0.5]
    backends = ["numpy", "numba"] if fused_available() else ["numpy"]
    runs = [simulate(TrussModel(s), s.nodes, v0, 0.3, dt=2e-4, integrator="verlet", backend=b,
                     record=Recorder(every=50, fields=("x", "law_state"))) for b in backends]
    total, dissipated = runs[0].energy[:, 2], runs[0].energy[-1, 3]
    assert dissipated > 1e-3 and np.abs(total - total[0]).max() <= 1e-3 * dissipated
    for f in ("x", "law_states", "energy"):
        assert np.array_equal(getattr(runs[0], f), getattr(runs[-1], f)), f


def test_a_belt_loaded_and_let_go_in_statics_slips_at_its_ratios_and_dissipates_on_the_way_back() -> None:
    """The belt's free pulley held by a spring (without it, a belt that slips is nearly a mechanism: a frictionless
    one lets the pulley run round an ellipse of constant length)."""
    nodes = np.r_[_belt().nodes, [[-1.5, 0.6]]]
    fixed = np.ones((6, 2), dtype=bool)
    fixed[4] = False
    s = tf.Structure(nodes, [[i, (i + 1) % 5] for i in range(5)] + [[4, 5]], ["cable"] * 5 + ["bar"],
                     axial_stiffness=[EA] * 5 + [20.0], fixed=fixed).with_cluster([0, 1, 2, 3, 4, 0], friction=MU)
    path = trace_schedule(StaticProblem(s, loads={4: [-3.0, 1.2]}), [0.0, 1.0, 0.0], 0.05)
    assert path.success and path.iterations[1:].max() <= 5  # the loop's consistent tangent
    peak = int(np.argmax(path.load_factor))
    t = path.member_force[peak][:5]
    ratio = t[np.r_[1:5, 0]] / t
    bound = np.exp(MU * _loop_wraps(path.x[peak][:5]))
    slipping = np.isclose(np.maximum(ratio, 1 / ratio), bound, rtol=1e-9)
    assert slipping.any() and not slipping.all() and np.all(np.maximum(ratio, 1 / ratio) <= bound * (1 + 1e-9))
    work = path.law_state[:, s.clusters[0][-1]]
    assert work[peak] > 0 and work[-1] > work[peak] and np.all(np.diff(work) >= -1e-15)
