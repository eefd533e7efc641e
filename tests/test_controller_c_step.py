"""The whole MPC step in C (controller/native/mpc_step.c) against the NumPy step and against
the daqp Python package: the same QP data, DAQP's C solve equal to the package's on the same
QPs, the same fallback on failed solves, refusal of bad input, the C path projection, and the
ctypes mirrors against the C layouts."""

import ctypes
import itertools
import math
import re
from dataclasses import replace

import daqp
import numpy as np
import pytest

from controller import LTVMPC, MPCConfig, ReferencePath, VehicleParams, make_maneuver, native_kernel
from controller import sample_record as sr
from controller.native_controller import Tuning
from controller.native_sources import NATIVE_DIR
from controller.qp_record import record_qps
from controller.simulate import bicycle_plant_rhs

pytestmark = pytest.mark.skipif(
    native_kernel.unavailable_reason() is not None,
    reason=f"native kernel unavailable: {native_kernel.unavailable_reason()}",
)
VARIANTS = list(
    itertools.product(("path", "paper"), ("euler", "zoh"), (0.0, 0.2), (0, 2), (True, False))
)


def _rk4(x: np.ndarray, delta: float, cfg: MPCConfig, substeps: int = 5) -> np.ndarray:
    """The nonlinear bicycle (constant forward speed) over one sample, steering held."""
    h = cfg.T / substeps
    for _ in range(substeps):
        k1 = bicycle_plant_rhs(0, x, delta, cfg.vehicle)
        k2 = bicycle_plant_rhs(0, x + h / 2 * k1, delta, cfg.vehicle)
        k3 = bicycle_plant_rhs(0, x + h / 2 * k2, delta, cfg.vehicle)
        k4 = bicycle_plant_rhs(0, x + h * k3, delta, cfg.vehicle)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _lockstep(cfg: MPCConfig, path: ReferencePath, steps: int, x0: np.ndarray):
    """The NumPy step and the C step fed the same states (the NumPy loop's) and progress;
    returns both controllers, their recorded QPs and their step results."""
    pair = [LTVMPC(replace(cfg, kernel=k)) for k in ("python", "native")]
    assert [m.kernel for m in pair] == ["python", "native"] and pair[1]._c is not None
    records = [record_qps(m) for m in pair]
    x, s, results = np.array(x0, dtype=float), None, []
    for _ in range(steps):
        s = path.project(x[5], x[4], s).s
        results.append([m.step(x.copy(), path, s) for m in pair])
        x = _rk4(x, results[-1][0].delta, cfg)
    return pair, records, results


def _start(path: ReferencePath, s: float, lateral: float = 0.0, vx: float = 10.0) -> np.ndarray:
    X, Y, phi, _ = (float(v) for v in path.sample(s))
    return np.array([0.0, vx, phi, 0.0, Y + lateral * math.cos(phi), X - lateral * math.sin(phi)])


@pytest.mark.parametrize(("mode", "disc", "tau", "delay", "soft"), VARIANTS)
def test_the_c_step_builds_the_qp_of_the_numpy_step(mode, disc, tau, delay, soft):
    """Every QP of a closed loop (from 0.8 m off the path, so that bounds bind) is the NumPy
    step's to rounding: H, f, A and the bounds as the solver gets them; and the commands
    agree to 1e-12 rad."""
    kw = dict(output_mode=mode, discretization=disc, actuator_tau=tau, delay_steps=delay)
    if not soft:
        kw.update(e_lat_max=None, e_phi_max=None)
    path = make_maneuver("dlc")
    _, (ref, nat), results = _lockstep(MPCConfig(**kw), path, 40, _start(path, 30.0, 0.8))
    assert len(ref) == len(nat) == 40
    for a, b in zip(ref, nat, strict=True):
        for name in ("H", "f", "A", "lower", "upper"):
            u, v = getattr(a, name), getattr(b, name)
            finite = np.isfinite(u)
            assert np.array_equal(finite, np.isfinite(v)) and np.array_equal(u[~finite], v[~finite])
            assert np.abs(u[finite] - v[finite]).max() <= 2e-11 * max(np.abs(u[finite]).max(), 1)
    deltas = np.array([[r.delta for r in pair] for pair in results])
    assert np.abs(deltas[:, 0] - deltas[:, 1]).max() < 1e-12
    assert np.abs(np.diff(deltas[:, 0])).max() > 0.5 * MPCConfig().ddelta_max  # it steered


@pytest.mark.parametrize(("disc", "tau", "delay"), [("euler", 0.0, 0), ("zoh", 0.2, 2),
                                                     ("euler", 0.1, 1)])  # fmt: skip
def test_the_c_step_with_saturating_tyres_builds_the_qp_of_the_numpy_step(disc, tau, delay):
    """The same with tyres that saturate at 0.5 g, at and past their peaks (measured within
    2e-13; at 0.3 g, deep past the peaks, ZOH with a lag and two samples of delay makes the
    model so unstable that the two steps' last bits grow to 1e-8 within 60 steps)."""
    vehicle = VehicleParams(mu=0.5, tyre_shape=1.6)
    cfg = MPCConfig(discretization=disc, actuator_tau=tau, delay_steps=delay, vehicle=vehicle)
    path = make_maneuver("dlc")
    _, (ref, nat), results = _lockstep(cfg, path, 60, _start(path, 30.0, 0.8, vx=14.0))
    for a, b in zip(ref, nat, strict=True):
        for name in ("H", "f", "A", "lower", "upper"):
            u, v = getattr(a, name), getattr(b, name)
            finite = np.isfinite(u)
            assert np.abs(u[finite] - v[finite]).max() <= 2e-11 * max(np.abs(u[finite]).max(), 1)
    deltas = np.array([[r.delta for r in pair] for pair in results])
    assert np.abs(deltas[:, 0] - deltas[:, 1]).max() < 1e-12
    *_, linear = _lockstep(replace(cfg, vehicle=VehicleParams()), path, 60,
                           _start(path, 30.0, 0.8, vx=14.0))  # fmt: skip
    assert np.abs(deltas[:, 0] - [pair[0].delta for pair in linear]).max() > 0.005  # it mattered


def test_the_qp_comparison_catches_a_tiny_difference():
    """Negative control: the C step with its lateral weight changed by 1e-7 (relative) fails
    the QP-data tolerance above."""
    path = make_maneuver("dlc")
    x, cfg = _start(path, 30.0, 0.8), MPCConfig()
    ref = LTVMPC(replace(cfg, kernel="python"))
    nat = LTVMPC(replace(cfg, q=(cfg.q[0], cfg.q[1] * (1 + 1e-7))))
    records = record_qps(ref), record_qps(nat)
    ref.step(x, path, 30.0), nat.step(x, path, 30.0)
    (a,), (b,) = records
    assert np.abs(a.H - b.H).max() > 2e-11 * np.abs(a.H).max()


@pytest.mark.parametrize(("np_", "nc", "bounds"), [(20, 5, "paper"), (60, 30, "paper"),
                                                   (12, 3, "textbook")])  # fmt: skip
def test_daqp_in_c_solves_as_the_daqp_package(np_, nc, bounds):
    """The C step's DAQP (vendored sources, workspace kept between steps) against the daqp
    package on each QP of a closed loop with the steering saturated: the same exit flag and
    iteration count, solutions within 1e-12 (a different compiler rounds differently)."""
    cfg = MPCConfig(np=np_, nc=nc)
    if bounds == "paper":
        cfg = MPCConfig.paper_bounds(np=np_, nc=nc)
    path = make_maneuver("dlc")
    mpc = LTVMPC(cfg)
    records = record_qps(mpc)
    x, s, iterations, saturated = _start(path, 30.0, 1.5, vx=15.0), None, [], 0
    for _ in range(80):
        s = path.project(x[5], x[4], s).s
        step = mpc.step(x, path, s)
        iterations.append(step.iterations)
        saturated += step.saturated
        x = _rk4(x, step.delta, cfg)
    assert saturated > 5 or bounds == "textbook"
    assert max(iterations) > 1  # active sets, not only unconstrained optima
    for rec, iters in zip(records, iterations, strict=True):
        x_py, _, flag, info = daqp.solve(rec.H, rec.f, *rec.general, primal_tol=cfg.eps_abs,
                                         iter_limit=cfg.max_iter)  # fmt: skip
        assert flag == 1 and rec.x is not None
        assert info["iterations"] == iters
        np.testing.assert_allclose(rec.x, x_py, rtol=0, atol=1e-12 * (1 + np.abs(x_py).max()))


def test_failed_solves_fall_back_as_the_numpy_step():
    """At 1.5 m/s the Euler prediction is unstable and DAQP reports the QP infeasible: both
    steps apply the rest of the previous plan, count the same failures and recover alike."""
    path = make_maneuver("dlc")
    pair = [LTVMPC(MPCConfig(kernel=k)) for k in ("python", "native")]
    x = _start(path, 40.0, 0.5)
    out = []
    for vx in (10.0, 10.0, 1.5, 1.5, 1.5, 10.0, 10.0):
        x[1] = vx
        out.append([m.step(x, path, 40.0) for m in pair])
    solved = [[r.solved for r in pair] for pair in out]
    assert solved == [[True, True]] * 2 + [[False, False]] * 3 + [[True, True]] * 2
    assert [m.failures for m in pair] == [3, 3]
    plan = out[1][0].plan
    for k, pair_ in enumerate(out[2:5], start=1):  # the second plan's later moves, then 0
        expected = plan[k] if k < len(plan) else 0.0
        for r in pair_:
            assert r.status == "primal infeasible" and r.du == pytest.approx(expected, abs=1e-15)
    deltas = np.array([[r.delta for r in p] for p in out])
    assert np.abs(deltas[:, 0] - deltas[:, 1]).max() < 1e-14


def test_the_reference_rows_are_sampled_at_the_horizon_points():
    """The C step samples s0 + xdot T (k + delay), k = 1..Np, with the true speed."""
    path = make_maneuver("dlc")
    for delay in (0, 2):
        mpc = LTVMPC(MPCConfig(np=12, nc=3, delay_steps=delay))
        mpc.step(_start(path, 50.0, vx=0.7), path, 50.0)
        s = 50.0 + 0.7 * 0.05 * (np.arange(1, 13) + delay)
        assert np.array_equal(mpc._c.views["ref"], path.sample_table(s))


def test_bad_input_is_refused_with_the_numpy_steps_errors():
    """The same one-line errors as the NumPy step; nothing applied; the C object, given the
    bad state directly, holds the last command and says why."""
    path = make_maneuver("dlc")
    pair = [LTVMPC(MPCConfig(kernel=k)) for k in ("python", "native")]
    good = _start(path, 40.0, 0.3)
    for mpc in pair:
        mpc.step(good, path, 40.0)
    nan_speed, backwards = good.copy(), good.copy()
    nan_speed[1], backwards[1] = math.nan, -1.0
    bad_cases = [  # state, progress, keywords, error, message
        (nan_speed, 40.0, {}, ValueError, "state must be finite"),
        (backwards, 40.0, {}, ValueError, "xdot must be > 0"),
        (np.zeros((1, 6)), 40.0, {}, ValueError, r"6 values\), got shape \(1, 6\)"),
        ("abc", 40.0, {}, TypeError, "state must be 6 numbers"),
        (good, math.inf, {}, ValueError, "s0 must be finite, got inf"),
        (good, 40.0, {"delta_prev": math.nan}, ValueError, "delta_prev must be finite"),
    ]
    for state, s0, kw, error, message in bad_cases:
        for mpc in pair:
            with pytest.raises(error, match=message):
                mpc.step(state, path, s0, **kw)
    assert [m.steps for m in pair] == [1, 1]
    c = pair[1]._c
    held = pair[1].delta_prev
    c.views["input"][:6] = [0.0, math.nan, 0.0, 0.0, 0.0, 0.0]
    assert c._step_c(c.handle, path._native_path().address) == -1  # MPC_BAD_STATE
    assert c.views["output"][0] == held and c.views["output"][3] == 0.0 and c.steps == 1


def test_the_c_projection_equals_the_python_one():
    """path_project (used by the C step without a given progress) against ReferencePath.
    project: bitwise, on open and closed paths, with and without a hint, beyond the ends."""
    t = np.linspace(0.0, 2.0 * np.pi, 50, endpoint=False)
    paths = [make_maneuver("dlc"), make_maneuver("circle"),
             ReferencePath(10 * np.cos(t), 10 * np.sin(t), closed=True, window=3.0),
             ReferencePath([0.0, 1.0], [0.0, 0.5])]  # fmt: skip
    rng = np.random.default_rng(4)
    for path in paths:
        native = path._native_path()
        for k in range(300):
            X, Y, _, _ = path.sample(float(rng.uniform(-10.0, path.length + 10.0)))
            X, Y = float(X) + rng.normal(0.0, 2.0), float(Y) + rng.normal(0.0, 2.0)
            hint = None if k % 3 == 0 else float(rng.uniform(-5.0, 2 * path.length))
            proj = path.project(X, Y, hint)
            assert native.project(X, Y, hint) == (proj.s, proj.lateral_error)


def test_without_progress_the_c_step_projects_like_the_numpy_step():
    path = make_maneuver("lane_change")
    pair = [LTVMPC(MPCConfig(kernel=k)) for k in ("python", "native")]
    x = _start(path, 45.0, 0.4)
    for _ in range(5):
        steps = [m.step(x, path) for m in pair]
        assert steps[0].s0 == steps[1].s0 and steps[0].delta == pytest.approx(steps[1].delta,
                                                                             abs=1e-15)  # fmt: skip
        x = _rk4(x, steps[0].delta, pair[0].config)


def test_take_over_works_between_the_c_and_the_numpy_step():
    path = make_maneuver("lane_change")
    cfg = MPCConfig(actuator_tau=0.1, delay_steps=2)
    c_old, py_new = LTVMPC(cfg), LTVMPC(replace(cfg, np=30, nc=6, kernel="python"))
    c_new = LTVMPC(replace(cfg, np=30, nc=6))
    for _ in range(3):
        c_old.step(_start(path, 45.0, 0.5, vx=15.0), path, 45.0)
    for new in (py_new, c_new):
        new.take_over(c_old)
        assert new.delta_prev == c_old.delta_prev != 0.0
        assert new.in_flight == c_old.in_flight and len(new.in_flight) == 2
        assert new.delta_wheel == c_old.delta_wheel
    x = _start(path, 46.0, 0.5, vx=15.0)
    a, b = py_new.step(x, path, 46.0), c_new.step(x, path, 46.0)
    assert a.delta == pytest.approx(b.delta, abs=1e-14) and abs(a.du) <= cfg.ddelta_max


def test_the_ctypes_mirrors_match_the_c_layouts():
    """Struct sizes from the compiler (native_layout) and the record indices in the headers
    against the Python mirrors: a field added on one side only fails here."""
    from controller import native_controller as ncl
    from controller import native_step as ns
    from controller import sample_record as sr

    lib = native_kernel.load_library()
    ncl.declare_ctrl(lib)
    sizes = (ctypes.c_size_t * 8)()
    lib.native_layout(sizes)
    mirrors = (native_kernel._Kernel, native_kernel.PathData, ns.MPCSettings, ns._Views,
               ncl.SpeedProfileData, ncl.SpeedPIData, ncl.CtrlSettings, ncl.Tuning)  # fmt: skip
    assert list(sizes) == [ctypes.sizeof(m) for m in mirrors]
    ctrl_h = (NATIVE_DIR / "controller.h").read_text()
    fields = {f.upper(): i for i, f in enumerate(sr.RECORD_FIELDS)}
    assert _enum(ctrl_h, "CTRL_OUT_", "STOP") == {**fields, "N": len(fields)}
    assert _enum(ctrl_h, "CTRL_IN_", "X") == {"X": 0, "Y": 1, "PSI": 2, "VX": 3, "VY": 4, "R": 5,
                                              "WHEEL": ncl.IN_WHEEL, "FINAL": ncl.IN_FINAL,
                                              "N": ncl.IN_N}  # fmt: skip
    stops = _enum(ctrl_h, "CTRL_", "STEPPED")
    assert stops == {"STEPPED": sr.STEPPED, "OFF_PATH": sr.OFF_PATH, "END": sr.END,
                     "FINAL": sr.FINAL, "TOO_SLOW": sr.TOO_SLOW,
                     "BAD_INPUT": sr.BAD_INPUT}  # fmt: skip
    step_h = (NATIVE_DIR / "mpc_step.h").read_text()
    assert _enum(step_h, "MPC_OUT_", "DELTA")["N"] == ns.OUT_N
    assert _enum(step_h, "MPC_IN_", "STATE") == {"STATE": 0, "S0": ns.IN_S0,
                                                 "DELTA_PREV": ns.IN_DELTA_PREV,
                                                 "WHEEL": ns.IN_WHEEL, "GIVEN": ns.IN_GIVEN,
                                                 "N": ns.IN_N}  # fmt: skip
    assert _enum(step_h, "MPC_GIVEN_", "S0") == {"S0": ns.GIVEN_S0,
                                                 "DELTA_PREV": ns.GIVEN_DELTA_PREV,
                                                 "WHEEL": ns.GIVEN_WHEEL}  # fmt: skip
    assert _enum(step_h, "MPC_STATE_", "U_PREV")["SENT"] == ns.STATE_SENT


def _enum(header: str, prefix: str, first: str) -> dict[str, int]:
    """The members (without the prefix) and values of the C enum whose first member is
    ``prefix + first``."""
    body = re.search(r"enum \{\s*(" + prefix + first + r"\b[^}]*)\}", header).group(1)
    members, value = {}, -1
    for item in (x.strip() for x in body.split(",") if x.strip()):
        name, _, explicit = item.partition("=")
        value = int(explicit) if explicit.strip() else value + 1
        members[name.strip().removeprefix(prefix)] = value
    return members


def test_the_c_step_refuses_settings_it_cannot_run():
    from controller.native_step import NativeMPC

    lib = native_kernel.load_library()
    with pytest.raises(ValueError, match="solves with DAQP, not 'osqp'"):
        NativeMPC(lib, MPCConfig(qp_solver="osqp"))
    bad = MPCConfig()
    object.__setattr__(bad, "T", -0.05)  # past MPCConfig's own check
    with pytest.raises(ValueError, match="cannot be built"):
        NativeMPC(lib, bad)


def test_the_c_objects_survive_any_input():
    """Random states, progress and wheel angles from ordinary to absurd (1e300, NaN, inf,
    negative speeds) fed past Python's checks: the C step never crashes, always commands a
    finite angle within the bounds, and refuses exactly the non-finite or backward states."""
    from controller.native_controller import NativeController
    from controller.speed import SpeedController
    from controller.speed_profile import SpeedProfile

    path = make_maneuver("circle")
    cfg = MPCConfig(actuator_tau=0.1, delay_steps=1)
    mpc, ctrl = LTVMPC(cfg)._c, NativeController(
        cfg, path, SpeedProfile.constant(10.0), SpeedController("torque"), s_start=0.0,
        measured_wheel=True,
    )  # fmt: skip
    rng = np.random.default_rng(2)
    values = np.array([0.0, 1.0, -1.0, 1e-300, 1e300, -1e300, math.inf, -math.inf, math.nan])
    address = path._native_path().address
    refused = 0
    for _ in range(1500):
        x = np.where(rng.random(6) < 0.2, rng.choice(values, 6), rng.normal(0.0, 30.0, 6))
        buf = mpc.views["input"]
        buf[:9] = [*x, rng.choice(values), rng.choice(values), rng.choice(values)]
        buf[9] = rng.integers(0, 8) if rng.random() < 0.9 else rng.choice(values)
        code = mpc._step_c(mpc.handle, address)
        expected_ok = np.isfinite(x).all() and x[1] > 0
        assert (code == 0) == bool(expected_ok and _given_finite(buf)), (x, buf)
        refused += code != 0
        delta = mpc.views["output"][0]
        assert math.isfinite(delta) and abs(delta) <= cfg.delta_max
        rec = ctrl.step(x[[5, 4, 2, 1, 0, 3]], rng.choice(values), False)
        assert math.isfinite(rec[sr.DELTA]) and abs(rec[sr.DELTA]) <= cfg.delta_max
        assert math.isfinite(rec[sr.LONGITUDINAL])
    assert 100 < refused < 1400
    X, Y, phi, _ = (float(v) for v in path.sample(10.0))  # back on the path: it steps again
    rec = ctrl.step(np.array([X, Y, phi, 10.0, 0.0, 0.0]), 0.0, False)
    assert (rec[sr.STOP], rec[sr.MPC_CODE], rec[sr.QP_SOLVED]) == (sr.STEPPED, 0.0, 1.0)
    assert rec[sr.S] % path.length == pytest.approx(10.0, abs=1e-6)  # laps unwrapped


def _given_finite(buf: np.ndarray) -> bool:
    """Whether the progress, last command and wheel angle flagged as given are finite."""
    given = int(buf[9]) if 0.0 <= buf[9] <= 7.0 else 0  # anything else: nothing given
    return all(math.isfinite(buf[i]) for i, bit in ((6, 1), (7, 2), (8, 4)) if given & bit)


def test_weights_and_bounds_tuned_between_steps_act_from_the_next_step():
    """mpc_tune on a running C step: its next QP is the NumPy step's built with the new
    settings from the same state; switching a corridor off, or a negative weight, is refused
    and changes nothing."""
    from controller.native_controller import declare_ctrl

    lib = native_kernel.load_library()
    declare_ctrl(lib)
    path = make_maneuver("dlc")
    old, new = MPCConfig(), MPCConfig(q=(500.0, 30000.0), r=2e5, rho=300.0,
                                      delta_max=math.radians(4.0), ddelta_max=0.01,
                                      eps_max=5.0, e_lat_max=0.6, e_phi_max=0.3)  # fmt: skip
    nat = LTVMPC(old)
    x = _start(path, 30.0, 0.8)
    for _ in range(3):
        nat.step(x, path, 30.0)
    tuning, refused = Tuning.of(new), Tuning.of(replace(new, e_lat_max=None))
    assert lib.mpc_tune(nat._c.handle, ctypes.byref(refused)) == -1
    refused.e_lat_max, refused.r = new.e_lat_max, -1.0
    assert lib.mpc_tune(nat._c.handle, ctypes.byref(refused)) == -1
    assert lib.mpc_tune(nat._c.handle, ctypes.byref(tuning)) == 0
    ref = LTVMPC(replace(new, kernel="python"))
    records = record_qps(ref), record_qps(nat)
    u = nat.delta_prev
    a, b = (m.step(x, path, 30.0, delta_prev=u) for m in (ref, nat))
    (qa,), (qb,) = records
    for name in ("H", "f", "A", "lower", "upper"):
        u_, v_ = getattr(qa, name), getattr(qb, name)
        finite = np.isfinite(u_)
        assert np.abs(u_[finite] - v_[finite]).max() <= 2e-11 * max(np.abs(u_[finite]).max(), 1)
    assert a.delta == pytest.approx(b.delta, abs=1e-14) and abs(b.du) <= new.ddelta_max
