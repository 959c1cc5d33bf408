"""The implicit fork coupling: why the law is there, and that it is right on an analytic case."""

import math

import mujoco
import numpy as np
import pytest

from forksim.damper.passive import LinearDamper, LockoutDamper
from forksim.errors import ParameterError, SimulationDiverged
from forksim.fork.coupling import ForkCoupling
from forksim.fork.springs import CoilSpring

ONE_MASS = """<mujoco><option timestep="0.001" integrator="{integrator}" gravity="0 0 0"/>
<worldbody><body name="mass"><joint name="fork" type="{jtype}" axis="0 0 1"/>
<inertial pos="0 0 0" mass="{mass}" diaginertia="1 1 1"/></body></worldbody></mujoco>"""


def one_mass(mass=3.0, integrator="implicitfast", jtype="slide"):
    m = mujoco.MjModel.from_xml_string(ONE_MASS.format(mass=mass, integrator=integrator, jtype=jtype))
    return m, mujoco.MjData(m)


def simulate(damper, spring, *, mass, x0, steps, naive=False):
    """Mass on the fork joint released from x0; returns travel and total energy after each step."""
    m, d = one_mass(mass)
    c = ForkCoupling(m, d, "fork", damper, spring)
    d.qpos[0] = x0
    c.reset()
    x, e = [], []
    for _ in range(steps):
        if naive:  # the explicit coupling the law replaces: this step's force, no implicit term
            m.dof_damping[0] = 0.0
            d.qfrc_applied[0] = -(damper.force_n() + spring.force_n(c.travel_m))
        else:
            c.before_step()
        mujoco.mj_step(m, d)
        try:
            c.after_step(m.opt.timestep)
        except SimulationDiverged:      # the damper's force beyond any fork's: blown up
            assert naive
            break
        x.append(c.travel_m)
        e.append(0.5 * mass * c.rate_m_s**2 + spring.energy_j(c.travel_m))
        if not math.isfinite(e[-1]) or e[-1] > 1e9:
            break
    return np.array(x), np.array(e)


# A locked fork, linearised: oil column k = beta A^2 / V ~ 6e6 N/m (docs/fork.md) and the rate
# sensitivity a locked LockoutDamper reports at 1 ms, k dt / (1 + k dt / c_bleed) ~ 5e3 N s/m,
# on ~3 kg of unsprung mass: omega = 1414 rad/s, omega dt = 1.41.
K_LOCK, C_LOCK, M_UNSPRUNG = 6.0e6, 5.0e3, 3.0


def test_stiff_locked_fork_is_stable_with_the_coupling_law():
    x, e = simulate(LinearDamper(damping_n_s_m=C_LOCK), CoilSpring(rate_n_m=K_LOCK, preload_n=0.0),
                    mass=M_UNSPRUNG, x0=1e-3, steps=2000)
    e0 = 0.5 * K_LOCK * 1e-6
    assert len(e) == 2000 and np.all(np.isfinite(x))
    assert np.all(np.diff(np.r_[e0, e]) <= 1e-12 * e0)  # never creates energy, not once
    assert e[-1] < 1e-6 * e0 and abs(x[-1]) < 1e-6


def test_stiff_locked_fork_blows_up_with_the_naive_explicit_coupling():
    x, e = simulate(LinearDamper(damping_n_s_m=C_LOCK), CoilSpring(rate_n_m=K_LOCK, preload_n=0.0),
                    mass=M_UNSPRUNG, x0=1e-3, steps=2000, naive=True)
    e0 = 0.5 * K_LOCK * 1e-6
    # explicit step: x'' = -(k x + c v)/m is unstable at 1 ms once c dt / m > 2 - k dt^2 / (2 m) = 1
    assert C_LOCK * 1e-3 / M_UNSPRUNG > 2 - K_LOCK * 1e-6 / (2 * M_UNSPRUNG)
    assert e.max() > 1e6 * e0  # energy grows by orders of magnitude within the run
    assert len(e) < 200


def test_coupling_matches_the_analytic_damped_oscillator():
    """A soft fork (k = 9 kN/m, c = 150 N s/m, 35 kg): travel follows the closed form within 3 % of X0.

    The law is first order: its k dt term adds 9 N s/m (6 % of c) of numerical damping, which is
    the 2 % drift seen over these 3.4 cycles; it must not be worse.
    """
    k, c, mass, x0 = 9000.0, 150.0, 35.0, 0.02
    x, _ = simulate(LinearDamper(damping_n_s_m=c), CoilSpring(rate_n_m=k, preload_n=0.0),
                    mass=mass, x0=x0, steps=1500)
    t = np.arange(1, 1501) * 1e-3
    wn = math.sqrt(k / mass)
    z = c / (2 * math.sqrt(k * mass))
    wd = wn * math.sqrt(1 - z * z)
    exact = x0 * np.exp(-z * wn * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    assert np.max(np.abs(x - exact)) < 0.03 * x0


def test_coupling_sets_the_law_terms_and_exposes_logging_values():
    m, d = one_mass(3.0)
    spring = CoilSpring(rate_n_m=8000.0, preload_n=50.0)
    damper = LinearDamper(damping_n_s_m=700.0)
    c = ForkCoupling(m, d, "fork", damper, spring)
    d.qpos[0], d.qvel[0] = 0.01, 0.3
    c.reset()
    damper.advance(1e-3, 0.01, 0.3)  # the last step's damper state
    c.before_step()
    assert m.dof_damping[0] == pytest.approx(700.0 + 8000.0 * 1e-3)
    assert d.qfrc_applied[0] == pytest.approx(-(50.0 + 80.0 + 700.0 * 0.3) + 700.0 * 0.3)
    mujoco.mj_step(m, d)
    c.after_step(1e-3)
    assert c.travel_m == d.qpos[0] and c.rate_m_s == d.qvel[0]
    assert c.damper_force_n == pytest.approx(700.0 * d.qvel[0])
    assert c.spring_force_n == pytest.approx(50.0 + 8000.0 * d.qpos[0])
    assert c.force_n == pytest.approx(c.damper_force_n + c.spring_force_n)


def test_coupling_refuses_a_missing_joint_a_hinge_and_an_explicit_integrator():
    m, d = one_mass()
    with pytest.raises(ParameterError, match="fork joint 'steer' not found"):
        ForkCoupling(m, d, "steer", LinearDamper(), CoilSpring())
    m, d = one_mass(jtype="hinge")
    with pytest.raises(ParameterError, match="must be a slide joint"):
        ForkCoupling(m, d, "fork", LinearDamper(), CoilSpring())
    m, d = one_mass(integrator="RK4")
    with pytest.raises(ParameterError, match="treats joint damping implicitly.*got mjINT_RK4"):
        ForkCoupling(m, d, "fork", LinearDamper(), CoilSpring())
    m, d = one_mass(integrator="Euler")
    ForkCoupling(m, d, "fork", LinearDamper(), CoilSpring())  # Euler integrates joint damping implicitly...
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    with pytest.raises(ParameterError, match="mjINT_EULER with eulerdamp disabled"):  # ...unless told not to
        ForkCoupling(m, d, "fork", LinearDamper(), CoilSpring())


def test_split_step_gives_the_same_step_whatever_the_call_order():
    """before_step before mj_step, before mj_step1, or between mj_step1 and mj_step2: the same step.
    (MuJoCo takes the passive damping force in step1 and the implicit term in step2, so the coupling
    writes the next step's damping at the end of after_step.) A lockout on a moving mass makes the
    sensitivity jump step to step, where a late dof_damping write would show."""
    runs = {}
    for order in ("full", "split", "late"):
        m, d = one_mass(3.0)
        c = ForkCoupling(m, d, "fork", LockoutDamper(), CoilSpring(rate_n_m=2.0e4, preload_n=0.0))
        d.qpos[0], d.qvel[0] = 0.02, 2.0
        c.reset()
        xs = []
        for _ in range(300):
            if order == "full":
                c.before_step()
                mujoco.mj_step(m, d)
            elif order == "split":
                c.before_step()
                mujoco.mj_step1(m, d)
                mujoco.mj_step2(m, d)
            else:
                mujoco.mj_step1(m, d)
                c.before_step()
                mujoco.mj_step2(m, d)
            c.after_step(1e-3)
            xs.append((c.travel_m, c.rate_m_s, c.force_n))
        runs[order] = np.array(xs)
    assert np.ptp(runs["full"][:, 2]) > 500.0  # the blow-off worked: the sensitivity really changed
    np.testing.assert_array_equal(runs["full"], runs["split"])
    np.testing.assert_array_equal(runs["full"], runs["late"])


def test_a_fork_driven_past_its_air_chamber_stops_with_the_time_and_cause():
    from forksim.errors import SimulationDiverged
    from forksim.fork.springs import air_spring_for_sag
    m, d = one_mass(3.0)
    c = ForkCoupling(m, d, "fork", LinearDamper(), air_spring_for_sag())
    d.time, d.qpos[0] = 1.25, 0.5  # far beyond the chamber: the piston would pass the top cap
    with pytest.raises(SimulationDiverged, match=r"at t = 1.2500 s: spring: air spring: travel 0.5 m empties a chamber"):
        c.before_step()
