"""The per-sample controller in C (controller/native/controller.c) against its Python
reference (PythonSampleController, NumPy step): closed loops around a bicycle plant with
speed, steering lag and a delay, the speed loop and the schedule's band choice, refusal of
bad input, and closed loops of the runner around the vehicle FMU."""

import ctypes
import math
from dataclasses import replace

import numpy as np
import pytest

from controller import MPCConfig, VehicleParams, make_maneuver, native_kernel
from controller import sample_record as sr
from controller.horizon_schedule import HorizonBand, HorizonSchedule
from controller.native_controller import NativeController, SpeedPIData, SpeedProfileData, Tuning
from controller.sample_controller import PythonSampleController, sample_controller
from controller.simulate import bicycle_plant_rhs
from controller.speed import SpeedController
from controller.speed_profile import SpeedProfile

pytestmark = pytest.mark.skipif(
    native_kernel.unavailable_reason() is not None,
    reason=f"native kernel unavailable: {native_kernel.unavailable_reason()}",
)
# the fields both controllers fill (the wall times differ, the C one fills more)
COMPARED = ("stop", "s", "x_ref", "y_ref", "psi_ref", "lateral_error", "yaw_error", "delta",
            "longitudinal", "v_target", "slack", "saturated", "qp_solved", "qp_iterations",
            "np", "nc")  # fmt: skip


def _plant_step(x: np.ndarray, u: float, a: float, cfg: MPCConfig, tau: float) -> np.ndarray:
    """The bicycle plant ``[vy, vx, phi, r, Y, X, wheel]`` over one sample (RK4, 5 substeps):
    the wheel follows the command with the lag ``tau`` (0: at once), vx with acceleration a."""
    h = cfg.T / 5

    def rhs(z: np.ndarray) -> np.ndarray:
        wheel = z[6] if tau > 0 else u
        dz = np.append(bicycle_plant_rhs(0, z[:6], wheel, cfg.vehicle), 0.0)
        dz[1] = a
        dz[6] = (u - z[6]) / tau if tau > 0 else 0.0
        return dz

    for _ in range(5):
        k1 = rhs(x)
        k2 = rhs(x + h / 2 * k1)
        k3 = rhs(x + h / 2 * k2)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + rhs(x + h * k3))
    return x


def _loop(kind, cfg, path, speed, *, schedule=None, tau=0.0, steps=200, vx0=10.0, delay=0):
    """Records of ``kind`` steering the bicycle plant (acceleration command, a real steering
    delay of ``delay`` samples, the wheel angle measured when the plant lags) from the start
    of ``path``; and the controller."""
    X0, Y0, phi0, _ = (float(v) for v in path.sample(0.0))
    x = np.array([0.0, vx0, phi0, 0.0, Y0, X0, 0.0])
    supervision = sr.Supervision(5.0, 0.0, math.inf if path.closed else path.length - 1e-6)
    ctrl = kind(cfg, path, speed, SpeedController("acceleration", T=cfg.T), schedule,
                s_start=0.0, supervision=supervision, measured_wheel=tau > 0)  # fmt: skip
    records, in_flight = [], [0.0] * delay
    for k in range(steps):
        rec = ctrl.step(np.array([x[5], x[4], x[2], x[1], x[0], x[3]]), x[6], k == steps - 1)
        records.append(rec)
        if rec[sr.STOP]:
            break
        in_flight.append(rec[sr.DELTA])
        x = _plant_step(x, in_flight.pop(0), rec[sr.LONGITUDINAL], cfg, tau)
    return np.array(records, dtype=float), ctrl


def _compare(cfg: MPCConfig, path, speed, **kw) -> tuple[np.ndarray, np.ndarray]:
    """Both controllers' loops; they must agree to 1e-9 in every field but the wall times,
    stop at the same sample and switch at the same samples."""
    a, ref = _loop(PythonSampleController, replace(cfg, kernel="python"), path, speed, **kw)
    b, nat = _loop(NativeController, cfg, path, speed, **kw)
    assert a.shape == b.shape and a[-1, sr.STOP] == b[-1, sr.STOP]
    stepped = a[:, sr.STOP] == sr.STEPPED
    for name in COMPARED:
        i = sr.RECORD_FIELDS.index(name)
        rows = slice(None) if i <= sr.YAW_ERROR else stepped
        np.testing.assert_allclose(b[rows, i], a[rows, i], rtol=0, atol=1e-9, err_msg=name)
    assert [(s.step, s.band_from, s.band_to) for s in ref.switches] == [
        (s.step, s.band_from, s.band_to) for s in nat.switches
    ]
    assert ref.failures == nat.failures
    return a, b


def test_c_controller_drives_the_dlc_as_its_python_reference():
    path = make_maneuver("dlc")
    a, _ = _compare(MPCConfig(), path, SpeedProfile.constant(10.0), steps=400)
    assert np.abs(a[:, sr.LATERAL_ERROR]).max() > 0.01 and a[-1, sr.STOP] == sr.END


def test_c_controller_with_schedule_lag_delay_and_speed_profile():
    """A speed ramp through three bands (the hand-over at each switch), a 0.1 s steering lag
    modelled and measured, one sample of command delay compensated, a speed profile."""
    path = make_maneuver("lane_change", x_center=60.0)
    speed = SpeedProfile([0.0, 30.0, 90.0], [10.0, 10.0, 16.0])
    bands = (HorizonBand(None, 43.0, 12, 3), HorizonBand(43.0, 50.0, 25, 6),
             HorizonBand(50.0, None, 20, 4))  # fmt: skip
    cfg = MPCConfig(actuator_tau=0.1, delay_steps=1)
    a, _ = _compare(cfg, path, speed, schedule=HorizonSchedule(bands), tau=0.1, delay=1,
                    steps=160)  # fmt: skip
    assert len(np.unique(a[:, sr.NP][a[:, sr.STOP] == 0])) == 3
    assert np.ptp(a[:, sr.V_TARGET][a[:, sr.STOP] == 0]) > 5.0


@pytest.mark.parametrize(
    "case", ["dlc 54", "dlc 54 paper bound", "zoh paper outputs", "circuit file", "delay 3",
             "circuit, saturating tyres"]
)  # fmt: skip
def test_c_controller_closed_loops_equal_the_python_reference(case):
    """54 km/h, the steering saturated at the paper's bound, ZOH with the
    paper's outputs, a closed path file with its speed column (periodic profile), three
    samples of delay compensated against a lagging plant, tyres that saturate at 0.2 g (the
    file's speed capped by their grip)."""
    path, speed, kw = make_maneuver("dlc"), SpeedProfile.constant(15.0), {"vx0": 15.0}
    cfg = MPCConfig()
    if case == "dlc 54 paper bound":
        cfg = MPCConfig.paper_bounds()
    elif case == "zoh paper outputs":
        cfg = MPCConfig(discretization="zoh", output_mode="paper")
    elif case.startswith("circuit"):
        from controller.reference import load_path_file
        from cosim.closedloop.path_files import EXAMPLES_DIR

        smoothed = load_path_file(str(EXAMPLES_DIR / "circuit.csv"), 0.0, 2.7, cfg.delta_max)
        path, speed = smoothed.path, smoothed.speed_profile()
        kw = {"vx0": float(speed(0.0)), "steps": 700}
        if case.endswith("tyres"):
            cfg = MPCConfig(vehicle=VehicleParams(mu=0.2, tyre_shape=1.6), actuator_tau=0.1)
            kw.update(tau=0.1)
    elif case == "delay 3":
        cfg, kw = MPCConfig(actuator_tau=0.2, delay_steps=3), {"vx0": 15.0, "tau": 0.2,
                                                              "delay": 3}  # fmt: skip
    a, _ = _compare(cfg, path, speed, **{"steps": 400, **kw})
    if case == "dlc 54 paper bound":
        assert np.nansum(a[:, sr.SATURATED]) > 10
    if case == "circuit file":
        assert speed.period == path.length and np.ptp(a[:, sr.V_TARGET][:-1]) > 2.0
        assert a[-1, sr.S] > path.length  # more than a lap: the periodic profile was used
    if case.endswith("tyres"):  # the grip of 0.2 g capped the file's speed
        stepped = a[:, sr.STOP] == sr.STEPPED
        file_speed = np.array([speed(s) for s in a[stepped, sr.S]])
        assert np.min(a[stepped, sr.V_TARGET] - file_speed) < -2.0


def test_the_speed_profile_and_the_pi_loop_in_c_equal_python():
    lib = native_kernel.load_library()
    fn = {name: getattr(lib, name) for name in ("profile_speed", "profile_slope")}
    for f in fn.values():
        f.argtypes, f.restype = [ctypes.c_void_p, ctypes.c_double], ctypes.c_double
    rng = np.random.default_rng(8)
    for period in (None, 150.0):
        s_nodes = np.array([0.0, 20.0, 20.5, 70.0, 140.0])
        profile = SpeedProfile(s_nodes, [10.0, 10.0, 14.0, 9.0, 12.0], period=period)
        data = SpeedProfileData(s_nodes.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                                profile._v.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                                5, period or 0.0, 0)  # fmt: skip
        for s in [*rng.uniform(-50.0, 400.0, 300), *s_nodes, -1.0, 0.0, 400.0]:
            assert fn["profile_speed"](ctypes.byref(data), s) == profile(float(s))
            assert fn["profile_slope"](ctypes.byref(data), s) == profile.slope(float(s))
    command = lib.speed_pi_command
    command.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_double]
    command.restype = ctypes.c_double
    for mode, code in (("torque", 0), ("acceleration", 1), ("speed", 2)):
        sc = SpeedController(mode, kp=2.0, ki=0.5, c_drag=0.4, c_roll=0.012,
                             speed_limits=(0.0, 20.0))  # fmt: skip
        pi = SpeedPIData(code, sc.T, sc.kp, sc.ki, *sc.accel_limits, sc.mass, sc.wheel_radius,
                         sc.c_drag, sc.c_roll, *sc.speed_limits, 0.0, 0)  # fmt: skip
        saturated = 0
        for v, v_target, a in zip(rng.uniform(0.0, 25.0, 200), rng.uniform(0.0, 25.0, 200),
                                  rng.normal(0.0, 1.0, 200), strict=True):  # fmt: skip
            assert command(ctypes.byref(pi), v, v_target, a) == sc.command(v, v_target, a)
            assert pi.integral == sc.integral and bool(pi.saturated) == sc.saturated
            saturated += sc.saturated
        assert saturated > 10  # the limits and the anti-windup were exercised


def test_the_c_schedule_chooses_the_bands_python_chooses():
    """A speed going up and down through edges, a gap and beyond closed outer bands: the same
    band every sample (hysteresis), the same samples flagged outside every band."""
    bands = (HorizonBand(20.0, 40.0, 8, 2), HorizonBand(40.0, 50.0, 12, 3),
             HorizonBand(55.0, 70.0, 16, 4))  # fmt: skip
    schedule = HorizonSchedule(bands, hysteresis_kmh=2.0)
    path = make_maneuver("dlc", x_end=2000.0)
    ctrl = NativeController(MPCConfig(), path, SpeedProfile.constant(15.0), None, schedule,
                            s_start=0.0)  # fmt: skip
    speeds_kmh = np.concatenate((np.linspace(10, 80, 120), np.linspace(80, 10, 120),
                                 [41.0, 39.5, 38.5, 52.0, 53.5, 56.0, 54.0]))  # fmt: skip
    active, chosen = None, []
    for k, v in enumerate(speeds_kmh):
        y = np.array([20.0 + k, 0.0, 0.0, v / 3.6, 0.0, 0.0])
        rec = ctrl.step(y, None, False)
        active = schedule.select(v / 3.6 * 3.6, active)
        chosen.append((rec[sr.BAND], active))
        assert rec[sr.OUTSIDE] == (schedule.containing(v / 3.6 * 3.6) is None)
        assert rec[sr.NP] == bands[active].np
    assert all(c == p for c, p in chosen) and len({p for _, p in chosen}) == 3
    assert len(ctrl.switches) >= 5


def test_bad_input_holds_the_last_commands_and_says_so():
    """A non-finite measured signal (or wheel angle, where the model uses it) gives the last
    commands, stop BAD_INPUT and NaN tracking; the next good sample steps on."""
    path = make_maneuver("dlc")
    cfg = MPCConfig(actuator_tau=0.1)
    ctrl = NativeController(cfg, path, SpeedProfile.constant(10.0),
                            SpeedController("acceleration"), s_start=0.0,
                            measured_wheel=True)  # fmt: skip
    X, Y, phi, _ = (float(v) for v in path.sample(30.0))
    good = np.array([X, Y + 0.3, phi, 10.0, 0.0, 0.0])
    first = ctrl.step(good, 0.0, False)
    assert first[sr.STOP] == sr.STEPPED and first[sr.DELTA] != 0.0
    for y, wheel in ((np.where(np.arange(6) == 2, math.nan, good), 0.0), (good, math.inf)):
        rec = ctrl.step(y, wheel, False)
        assert rec[sr.STOP] == sr.BAD_INPUT
        assert (rec[sr.DELTA], rec[sr.LONGITUDINAL]) == (first[sr.DELTA], first[sr.LONGITUDINAL])
        assert all(math.isnan(v) for v in rec[sr.TRACKING])
    assert ctrl.step(good, 0.0, False)[sr.STOP] == sr.STEPPED
    plain = NativeController(MPCConfig(), path, SpeedProfile.constant(10.0), None, s_start=0.0,
                             measured_wheel=True)  # fmt: skip
    assert plain.step(good, math.nan, False)[sr.STOP] == sr.STEPPED  # the wheel is unused


@pytest.mark.parametrize(
    ("offset", "s", "vx", "final", "stop"),
    [(6.0, 30.0, 10.0, True, sr.OFF_PATH), (0.0, 179.0, 10.0, True, sr.END),
     (0.0, 30.0, 0.5, True, sr.FINAL), (0.0, 30.0, 0.5, False, sr.TOO_SLOW)],
)  # fmt: skip
def test_the_supervision_stops_as_its_python_reference(offset, s, vx, final, stop):
    path = make_maneuver("dlc")
    X, Y, phi, _ = (float(v) for v in path.sample(s))
    y = np.array([X, Y + offset, phi, vx, 0.0, 0.0])
    supervision = sr.Supervision(5.0, 0.0, 178.0)
    kinds = ((PythonSampleController, "python"), (NativeController, "auto"))
    recs = [
        kind(replace(MPCConfig(), kernel=k), path, SpeedProfile.constant(10.0), None, s_start=s,
             supervision=supervision).step(y, None, final)
        for kind, k in kinds
    ]  # fmt: skip
    assert recs[0][sr.STOP] == recs[1][sr.STOP] == stop
    assert recs[0][sr.TRACKING] == recs[1][sr.TRACKING]  # fmt: skip


def test_the_factory_picks_the_c_controller_for_the_native_step():
    path, speed = make_maneuver("dlc"), SpeedProfile.constant(10.0)
    kinds = [type(sample_controller(MPCConfig(**kw), path, speed, None, s_start=0.0))
             for kw in ({}, {"kernel": "python"}, {"qp_solver": "osqp"})]  # fmt: skip
    assert kinds == [NativeController, PythonSampleController, PythonSampleController]


def test_the_loop_comparison_catches_a_tiny_difference():
    """Negative control: the C controller with its lateral weight changed by 1e-6 (relative)
    steers more than 1e-9 rad off its reference."""
    path, speed, cfg = make_maneuver("dlc"), SpeedProfile.constant(10.0), MPCConfig()
    a, _ = _loop(PythonSampleController, replace(cfg, kernel="python"), path, speed, steps=150)
    q = (cfg.q[0], cfg.q[1] * (1 + 1e-6))
    b, _ = _loop(NativeController, replace(cfg, q=q), path, speed, steps=150)
    assert np.abs(a[:, sr.DELTA] - b[:, sr.DELTA]).max() > 1e-9


def _runner_records(scenario, perturb: float = 0.0):
    """The runner's record of ``scenario``, its steering sent times (1 + perturb)."""
    from cosim.closedloop import run_closed_loop
    from cosim.plant import open_plant

    plant = open_plant(scenario.plant, scenario.mapping, interface=scenario.interface)
    apply = plant.apply
    plant.apply = lambda delta, command: apply(delta * (1.0 + perturb), command)
    try:
        return run_closed_loop(scenario, plant)
    finally:
        plant.close()


@pytest.mark.slow
@pytest.mark.parametrize("case", ["dlc 36", "dlc 54", "lane change lag delay", "paper bound",
                                  "scheduled path file"])  # fmt: skip
def test_the_runner_with_the_c_controller_reproduces_the_numpy_loop(vehicle_fmu, case):
    """The vehicle FMU (CVode, rtol 1e-6) amplifies the last bits of its inputs: the NumPy
    loop with its steering changed by one part in 1e15 moves by up to ~1e-8 rad. The C loop
    must stay within a few times that of the NumPy loop (and within 1e-6 m in lateral error),
    with the same ending, QP failures and horizon switches. (The bicycle loops above hold
    the C controller to 1e-9 against a plant that does not amplify.)"""
    from cosim.closedloop import build_scenario, load_scenario
    from cosim.closedloop import timeseries as ts
    from cosim.closedloop.path_files import EXAMPLES_DIR

    kw = {
        "dlc 36": dict(maneuver="dlc", speed_kmh=36),
        "dlc 54": dict(maneuver="dlc", speed_kmh=54),
        "lane change lag delay": dict(maneuver="lane_change", speed_kmh=54, steering_delay_steps=1,
                                      controller={"actuator_tau": 0.1, "delay_steps": 1}),
        "paper bound": dict(maneuver="dlc", speed_kmh=54,
                            controller={"delta_max": math.radians(2.5)}),
    }  # fmt: skip
    if case == "scheduled path file":
        file, schedule = EXAMPLES_DIR.parent / "accelerating_lane_changes.toml", "lane_change"
        scenarios = [
            load_scenario(file, plant=str(vehicle_fmu), controller={"kernel": k},
                          horizons=str(EXAMPLES_DIR.parent / f"{schedule}.schedule.toml"))
            for k in ("python", "native")
        ]  # fmt: skip
    else:
        args = {**kw[case], "plant": str(vehicle_fmu)}
        ctrl = args.pop("controller", {})
        scenarios = [build_scenario(**args, controller={**ctrl, "kernel": k})
                     for k in ("python", "native")]  # fmt: skip
    numpy_run, native_run = (_runner_records(s) for s in scenarios)
    nudged = _runner_records(scenarios[0], 1e-15)
    a, b, c = numpy_run.summary, native_run.summary, nudged.summary
    ending = [(r.completed, r.reason, r.qp_failures, r.steps) for r in (a, b)]
    assert ending[0] == ending[1]
    switches = [r.horizon_switches or () for r in (a, b)]
    # the schedule switches up and down (the grip caps the speed at the faster lane changes)
    assert (len(switches[0]) >= 3) if case == "scheduled path file" else not switches[0]
    for wa, wb in zip(*switches, strict=True):
        assert (wa.time_s, wa.from_horizons, wa.to_horizons) == (
            wb.time_s, wb.from_horizons, wb.to_horizons,
        )  # fmt: skip
        assert wa.speed_kmh == pytest.approx(wb.speed_kmh, abs=1e-9)
    assert len(numpy_run.record) == len(native_run.record) == len(nudged.record) > 100
    for name in ("delta", "lateral_error", "longitudinal"):
        i = ts.INDEX[name]
        scale = np.nanmax(np.abs(numpy_run.record[:, i]))
        sensitivity = np.nanmax(np.abs(numpy_run.record[:, i] - nudged.record[:, i]))
        difference = np.nanmax(np.abs(numpy_run.record[:, i] - native_run.record[:, i]))
        assert difference <= 5.0 * sensitivity + 1e-12 * scale, name
    lateral = ts.INDEX["lateral_error"]
    assert np.nanmax(np.abs(numpy_run.record[:, lateral] - native_run.record[:, lateral])) < 1e-6
    assert c.completed == a.completed


def test_a_controller_tuned_before_it_steps_is_one_built_so():
    """ctrl_tune on every band (a schedule) before the first sample: the loop is bitwise the
    loop of a controller built with those weights and bounds; refused tunings change nothing."""
    path, speed = (
        make_maneuver("lane_change", x_center=60.0),
        SpeedProfile([0.0, 90.0], [10.0, 16.0]),
    )
    bands = (HorizonBand(None, 45.0, 12, 3), HorizonBand(45.0, None, 20, 5))
    old = MPCConfig()
    new = replace(old, q=(800.0, 20000.0), r=3e5, delta_max=math.radians(6.0), ddelta_max=0.012)
    built, tuned = (NativeController(cfg, path, speed, SpeedController("acceleration"),
                                     HorizonSchedule(bands), s_start=0.0)
                    for cfg in (new, old))  # fmt: skip
    with pytest.raises(ValueError, match="refused the tuning"):
        tuned.tune(replace(new, e_phi_max=None))
    negative = Tuning.of(new)
    negative.rho = -1.0  # past MPCConfig's own check
    assert tuned._lib.ctrl_tune(tuned.handle, ctypes.byref(negative)) == -1
    tuned.tune(new)
    X0, Y0, phi0, _ = (float(v) for v in path.sample(0.0))
    x = np.array([0.0, 10.0, phi0, 0.0, Y0, X0, 0.0])
    for k in range(120):
        y = np.array([x[5], x[4], x[2], x[1], x[0], x[3]])
        a, b = built.step(y, None, False), tuned.step(y, None, False)
        assert [v for i, v in enumerate(a) if i not in (sr.SOLVE_TIME_MS, sr.STEP_TIME_MS)] == [
            v for i, v in enumerate(b) if i not in (sr.SOLVE_TIME_MS, sr.STEP_TIME_MS)
        ], k
        x = _plant_step(x, a[sr.DELTA], a[sr.LONGITUDINAL], new, 0.0)
    assert len(built.switches) == 1 and np.abs(a[sr.DELTA]) > 0.0
