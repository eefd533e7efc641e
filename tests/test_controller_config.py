"""Configuration validation and bad input to the controller: clear one-line errors."""

import math

import numpy as np
import pytest

from controller import LTVMPC, MPCConfig, VehicleParams, make_maneuver


def test_defaults_are_the_textbook_settings():
    cfg = MPCConfig()
    assert (cfg.np, cfg.nc, cfg.T) == (20, 5, 0.05)
    assert cfg.q == (2000.0, 10000.0) and cfg.r == 5e5 and cfg.rho == 1000.0
    assert cfg.delta_max == pytest.approx(math.radians(10)) and cfg.ddelta_max == 0.0148
    assert cfg.eps_max == 10.0 and cfg.output_mode == "path" and cfg.discretization == "euler"
    v = cfg.vehicle
    assert (v.m, v.Iz, v.Ccf, v.Ccr, v.lf, v.lr) == (1723, 4175, 66900, 62700, 1.468, 1.232)
    assert VehicleParams.textbook().lf == 1.232 and VehicleParams.textbook().lr == 1.468
    assert MPCConfig.paper_bounds().delta_max == pytest.approx(math.radians(2.5))
    assert MPCConfig.paper_bounds(np=16, nc=3).np == 16
    assert hash(cfg) == hash(MPCConfig())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"np": 5, "nc": 6}, r"nc must be <= np, got nc=6 > np=5"),
        ({"np": 0}, r"MPCConfig.np must be an integer >= 1, got 0$"),
        ({"nc": 0}, r"MPCConfig.nc must be an integer >= 1, got 0$"),
        ({"np": 2.5}, r"np must be an integer >= 1, got 2.5$"),
        ({"np": True}, r"np must be an integer >= 1, got True$"),
        ({"T": 0.0}, r"MPCConfig.T must be a finite number > 0, got 0.0$"),
        ({"T": -0.05}, r"T must be a finite number > 0, got -0.05$"),
        ({"T": math.nan}, r"T must be a finite number > 0, got nan$"),
        ({"q": (1.0, -2.0)}, r"q\[1\] must be a finite number >= 0, got -2.0$"),
        ({"q": (math.inf, 1.0)}, r"q\[0\] must be a finite number >= 0, got inf$"),
        ({"q": (1.0,)}, r"q must be a pair"),
        ({"r": 0.0}, r"\.r must be a finite number > 0, got 0.0$"),
        ({"r": -1.0}, r"\.r must be a finite number > 0, got -1.0$"),
        ({"rho": math.nan}, r"rho must be a finite number > 0, got nan$"),
        ({"delta_max": 0.0}, r"\.delta_max must be a finite number > 0, got 0.0$"),
        ({"ddelta_max": -0.01}, r"ddelta_max must be a finite number > 0, got -0.01$"),
        ({"e_lat_max": -1.0}, r"e_lat_max must be a number > 0 \(inf allowed\), got -1.0$"),
        ({"output_mode": "states"}, r"output_mode must be one of \('path', 'paper'\)"),
        ({"discretization": "rk4"}, r"discretization must be one of \('euler', 'zoh'\)"),
        ({"v_min": 0.0}, r"v_min must be a finite number > 0, got 0.0$"),
        ({"max_iter": 0}, r"max_iter must be an integer >= 1, got 0$"),
        ({"osqp_settings": {"rhoo": 1.0}}, r"unknown OSQP setting\(s\) \['rhoo'\]"),
    ],
)
def test_bad_settings_are_rejected_by_name(kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        MPCConfig(**kwargs)


def test_bad_vehicle_parameters():
    with pytest.raises(ValueError, match=r"VehicleParams.m must be a finite number > 0"):
        VehicleParams(m=-1.0)
    with pytest.raises(ValueError, match=r"front_force_x_sign must be -1"):
        VehicleParams(front_force_x_sign=0.5)
    with pytest.raises(TypeError, match="must be a VehicleParams"):
        MPCConfig(vehicle={"m": 1500.0})


def test_from_dict_reads_a_toml_table_and_rejects_unknown_keys():
    cfg = MPCConfig.from_dict(
        {"np": 16, "nc": 3, "q": [1.0, 2.0], "e_phi_max": math.inf, "vehicle": {"lf": 1.232}}
    )
    assert (cfg.np, cfg.nc, cfg.q, cfg.e_phi_max, cfg.vehicle.lf) == (
        16,
        3,
        (1.0, 2.0),
        None,
        1.232,
    )
    assert cfg.n_soft == 1
    with pytest.raises(ValueError, match=r"unknown controller setting\(s\) \['Np'\]"):
        MPCConfig.from_dict({"Np": 20})
    with pytest.raises(ValueError, match=r"unknown vehicle parameter\(s\) \['mass'\]"):
        MPCConfig.from_dict({"vehicle": {"mass": 1500.0}})
    with pytest.raises(TypeError, match="must be a dict"):
        MPCConfig.from_dict([("np", 3)])
    full = MPCConfig(np=35, nc=5, e_lat_max=None, osqp_settings={"alpha": 1.5})
    assert MPCConfig.from_dict(full.to_dict()) == full


def test_bad_state_and_path_input():
    mpc = LTVMPC(MPCConfig())
    path = make_maneuver("dlc")
    good = np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"6 values\), got shape \(5,\)"):
        mpc.step(good[:5], path, 0.0)
    with pytest.raises(ValueError, match="state must be finite"):
        mpc.step(np.where(np.arange(6) == 3, np.nan, good), path, 0.0)
    with pytest.raises(ValueError, match=r"xdot must be > 0 \(forward driving\), got 0.0"):
        mpc.step(np.where(np.arange(6) == 1, 0.0, good), path, 0.0)
    with pytest.raises(TypeError, match="path must be a ReferencePath"):
        mpc.step(good, "dlc", 0.0)
    with pytest.raises(ValueError, match="s0 must be finite"):
        mpc.step(good, path, math.inf)
    with pytest.raises(TypeError, match="config must be an MPCConfig"):
        LTVMPC({"np": 20})
    assert mpc.steps == 0  # nothing was applied


def test_low_speed_is_linearised_at_v_min():
    """Below v_min the model is linearised at v_min. With ZOH the step solves; the paper's
    Euler prediction is unstable there (T * 2 (Ccf + Ccr) / (m xdot) > 2 below ~4 m/s), its
    QP is numerically singular, and the step is a bounded command (or a counted failure), not
    an exception."""
    path = make_maneuver("dlc")
    slow = np.array([0.0, 0.2, 0.0, 0.0, 0.3, 20.0])
    zoh = LTVMPC(MPCConfig(v_min=1.0, discretization="zoh"))
    a = zoh.step(slow, path, 40.0)
    assert a.solved and abs(a.delta) <= MPCConfig().delta_max
    # the reference is still sampled with the true speed
    np.testing.assert_allclose(zoh.prediction()[1][0, 0], path.sample(40.0 + 0.2 * 0.05)[2])
    for solver in ("osqp", "daqp"):
        euler = LTVMPC(MPCConfig(v_min=1.0, qp_solver=solver))
        b = euler.step(slow, path, 40.0)
        assert math.isfinite(b.delta) and abs(b.delta) <= MPCConfig().ddelta_max
        assert b.solved or (euler.failures == 1 and b.delta == 0.0)


def test_default_progress_comes_from_projection():
    path = make_maneuver("dlc")
    mpc = LTVMPC(MPCConfig())
    X, Y, phi, _ = (float(v) for v in path.sample(55.0))
    step = mpc.step(np.array([0.0, 10.0, phi, 0.0, Y, X]), path)
    assert step.s0 == pytest.approx(55.0, abs=1e-6)
