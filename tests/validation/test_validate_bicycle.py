"""The MuJoCo benchmark bicycle (models/benchmark) against the Whipple benchmark."""

import json

import mujoco
import numpy as np
import pytest

from forksim.validation import report as br
from forksim.validation import stability as bs
from forksim.validation import whipple as W
from forksim.cli import validate
from forksim.errors import ParameterError, UsageError

SCENE = br.benchmark_scene()


@pytest.fixture(scope="module")
def simulated():
    return bs.BicycleLinearizer(br.load_model(SCENE), options=br.METHODS["simulated"])


@pytest.fixture(scope="module")
def stiff():
    return bs.BicycleLinearizer(br.load_model(SCENE), options=br.METHODS["stiff"])


def test_model_loads_and_rolls_a_second_without_warnings():
    m = br.load_model(SCENE)
    d = mujoco.MjData(m)
    d.qvel[0] = 5.0
    d.joint("rear_wheel").qvel = 5.0 / 0.3
    d.joint("front_wheel").qvel = 5.0 / 0.35
    for _ in range(int(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning)
    assert d.ncon == 2
    assert 4.9 < d.qpos[0] < 5.1   # rolled 5 m at 5 m/s


def test_mjcf_reproduces_table_1(simulated):
    got = bs.whipple_params_from_model(simulated)
    for name, want in W.BENCHMARK.__dict__.items():
        assert getattr(got, name) == pytest.approx(want, rel=1e-6, abs=1e-6), name


@pytest.mark.parametrize("v", [3.0, 5.0])
def test_simulated_eigenvalues_within_5_percent(simulated, v):
    got = W.classify(simulated.lateral_modes(v).slow, v)
    want = W.classify(W.matrices().eigenvalues(v), v)
    assert set(got) == set(want) == {"weave", "capsize", "castor"}
    for k in want:
        assert got[k].real == pytest.approx(want[k].real, rel=0.05), k
        assert got[k].imag == pytest.approx(want[k].imag, rel=0.05, abs=1e-9), k


def test_simulated_weave_and_capsize_within_5_percent(simulated):
    weave, capsize = bs.stable_range(lambda v: simulated.lateral_modes(v).max_real_1_s,
                                     np.array([3.0, 4.0, 5.0, 6.0, 7.0]), xtol=1e-3)
    assert weave == pytest.approx(W.PUBLISHED_WEAVE_SPEED_M_S, rel=0.05)
    assert capsize == pytest.approx(W.PUBLISHED_CAPSIZE_SPEED_M_S, rel=0.05)


def test_no_slip_limit_reproduces_table_2(stiff):
    # With the contact time constant at 3e-5 s the MuJoCo model is the Whipple model to 0.1 %:
    # this catches any error in the MJCF's geometry or inertia, which the 5 % bound would not.
    for v in (1, 3, 5, 7, 10):
        modes = stiff.lateral_modes(float(v))
        got = W.classify(modes.slow, v)
        assert abs(got["weave"] - W.PUBLISHED_WEAVE[v]) < 1e-3 * abs(W.PUBLISHED_WEAVE[v])
        assert abs(got["castor"] - W.PUBLISHED_CASTOR[v]) < 1e-3 * abs(W.PUBLISHED_CASTOR[v])
        assert abs(got["capsize"] - W.PUBLISHED_CAPSIZE[v]) < 2e-4
        assert modes.fast.size == 2 and np.all(np.abs(modes.fast) > 1e4)   # one side-slip root per wheel
        assert modes.ignorable_coupling < 1e-5


@pytest.mark.parametrize("v", [3.0, 5.0])
def test_free_run_identification_agrees(simulated, v):
    # Roots identified from free RK4 runs (no Jacobian) against the continuous-time Jacobian of the
    # same contacts (as simulated, 1 ms time constant): the two routes must agree closely; both
    # within 5 % of the paper.
    free = W.classify(bs.identify_from_simulation(simulated, v), v)
    cont = bs.BicycleLinearizer(br.load_model(SCENE), options=bs.LinearizationOptions(method="continuous"))
    jac = W.classify(cont.lateral_modes(v).slow, v)
    want = W.classify(W.matrices().eigenvalues(v), v)
    for k in want:
        assert abs(free[k] - jac[k]) < 2e-3 * abs(want[k]), k
        assert free[k].real == pytest.approx(want[k].real, rel=0.05), k
        assert free[k].imag == pytest.approx(want[k].imag, rel=0.05, abs=1e-9), k


def test_linearization_is_deterministic():
    a = bs.BicycleLinearizer(br.load_model(SCENE)).lateral_modes(4.0)
    b = bs.BicycleLinearizer(br.load_model(SCENE)).lateral_modes(4.0)
    np.testing.assert_array_equal(a.slow, b.slow)


@pytest.mark.parametrize("v, recovers", [(5.0, True), (3.0, False)])
def test_push_recovers_at_5_and_falls_at_3(simulated, v, recovers):
    r = bs.push_test(simulated, v, impulse_n_s=10.0)
    assert r.lean_rad[int(0.2 / 0.0005)] < 0.0   # pushed to the left, it first leans left
    assert r.recovered is recovers
    assert r.fell is (not recovers)


def test_cli_json(tmp_path, capsys):
    png = tmp_path / "eig.png"
    rc = validate.main(["bicycle", "--speeds-m-s", "3,5", "--method", "simulated",
                        "--push-speeds-m-s", "5", "--plot", str(png), "--json", "--no-progress"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    sim = out["simulated"]
    assert sim["eigenvalues"]["5"]["weave"]["mujoco"][1] == pytest.approx(4.4649, rel=0.05)
    assert sim["weave_speed_m_s"] == pytest.approx(4.2924, rel=0.05)   # refined from the 3/5 grid
    assert out["push"][0]["recovered"] is True
    assert png.stat().st_size > 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("argv, field, error", [
    (["bicycle", "--speeds-m-s", "fast"], "--speeds-m-s", UsageError),
    (["bicycle", "--speeds-m-s=-1,2"], "--speeds-m-s", UsageError),
    (["bicycle", "--speeds-m-s", "0:10:1e-9"], "--speeds-m-s", UsageError),
    (["bicycle", "--model", "/nonexistent/bike.xml"], "/nonexistent/bike.xml", ParameterError),
    (["bicycle", "--steer", "handlebar", "--speeds-m-s", "5"], "--steer: the model has no joint 'handlebar'",
     UsageError),
    (["bicycle", "--free", "nope", "--speeds-m-s", "5"], "--free: the model has no joint 'nope'", UsageError),
    (["bicycle", "--hold", "fork", "--speeds-m-s", "5"], "--hold", UsageError),
])
def test_cli_bad_input_is_one_clear_error(argv, field, error):
    # a flag's own value is usage (exit 2); what it names failing at run time is exit 1
    with pytest.raises(error, match=field.replace("-", r"\-")):
        validate.main(argv + ["--no-progress"])
