"""The native (C) kernel against the NumPy reference: the same QP data on random states for
every model variant, the same closed loop, and the NumPy fallback without a C compiler.
The path's C sampling and segment search against its NumPy code (bitwise equal)."""

import itertools
import math

import numpy as np
import pytest

from controller import LTVMPC, MPCConfig, ReferencePath, VehicleParams, make_maneuver, native_kernel
from controller.cbuild import build_shared
from controller.simulate import simulate_bicycle
from controller.tyres import axle_peaks, peak_slip

needs_native = pytest.mark.skipif(
    native_kernel.unavailable_reason() is not None,
    reason=f"native kernel unavailable: {native_kernel.unavailable_reason()}",
)
BUFFERS = ("_h", "_f", "_th", "_e", "_lower", "_upper")
VARIANTS = list(
    itertools.product(("path", "paper"), ("euler", "zoh"), (0.0, 0.2), (0, 2), (True, False))
)


@pytest.fixture(scope="module")
def dlc():
    return make_maneuver("dlc")


def _pair(**kw):
    """NumPy and C kernel side by side (with OSQP, so that the C kernel alone runs: with DAQP
    the whole step is C, tested in test_controller_c_step.py)."""
    kw.setdefault("qp_solver", "osqp")
    return LTVMPC(MPCConfig(kernel="python", **kw)), LTVMPC(MPCConfig(kernel="native", **kw))


def _random_inputs(rng, path, delay):
    """A state anywhere near the path (any speed above 0, yaw on any branch), a reference
    sampled ahead of it, last command, wheel angle and commands in flight."""
    x = np.array([
        rng.normal(0.0, 0.5), rng.uniform(0.3, 35.0),
        rng.normal(0.0, 0.3) + 2.0 * math.pi * rng.integers(-2, 3), rng.normal(0.0, 0.3),
        rng.normal(1.0, 2.0), rng.uniform(-10.0, 170.0),
    ])  # fmt: skip
    s = x[5] + rng.normal(0.0, 1.0) + x[1] * np.arange(1, 21) * 0.05
    return (
        x,
        path.sample_table(s),
        rng.normal(0.0, 0.1),
        rng.normal(0.0, 0.1),
        rng.normal(0.0, 0.05, delay),
    )


@needs_native
@pytest.mark.parametrize(("mode", "disc", "tau", "delay", "soft"), VARIANTS)
def test_native_kernel_builds_the_same_qp_as_numpy(dlc, mode, disc, tau, delay, soft):
    kw = dict(output_mode=mode, discretization=disc, actuator_tau=tau, delay_steps=delay)
    if not soft:
        kw.update(e_lat_max=None, e_phi_max=None)
    rng = np.random.default_rng(12)
    for np_, nc in ((20, 5), (7, 7), (1, 1)):
        ref, nat = _pair(np=np_, nc=nc, **kw)
        assert (ref.kernel, nat.kernel) == ("python", "native")
        for _ in range(15):
            x, table, u_prev, wheel, sent = _random_inputs(rng, dlc, delay)
            for mpc in (ref, nat):
                mpc._sent.clear()
                mpc._sent.extend(sent.tolist())
            scales = [mpc._build(x.copy(), table[:np_], u_prev, wheel) for mpc in (ref, nat)]
            assert scales[1] == pytest.approx(scales[0], rel=1e-12)
            for name in BUFFERS:
                a, b = getattr(ref, name), getattr(nat, name)
                finite = np.isfinite(a)
                assert np.array_equal(finite, np.isfinite(b)), name
                size = max(np.abs(a[finite]).max(), 1e-300)
                # measured: <= 5.2e-13 (Euler), <= 5.2e-12 (ZOH, its matrix exponential)
                assert np.abs(a[finite] - b[finite]).max() <= 2e-11 * size, name


@needs_native
@pytest.mark.parametrize(("mode", "disc", "tau", "delay"),
                         list(itertools.product(("path", "paper"), ("euler", "zoh"), (0.0, 0.2),
                                                (0, 2))))  # fmt: skip
def test_native_kernel_with_saturating_tyres_builds_the_same_qp(dlc, mode, disc, tau, delay):
    """The same on states whose slip angles lie on both sides of the tyres' peaks."""
    vehicle = VehicleParams(mu=0.6, tyre_shape=1.7)
    kw = dict(output_mode=mode, discretization=disc, actuator_tau=tau, delay_steps=delay,
              vehicle=vehicle)  # fmt: skip
    rng = np.random.default_rng(21)
    ref, nat = _pair(np=20, nc=5, **kw)
    peak = peak_slip(2 * vehicle.Ccf, axle_peaks(vehicle.m, vehicle.lf, vehicle.lr, 0.6)[0], 1.7)
    beyond = 0
    for _ in range(30):
        x, table, u_prev, wheel, sent = _random_inputs(rng, dlc, delay)
        beyond += abs(wheel - (x[0] + vehicle.lf * x[3]) / max(x[1], 1.0)) > peak
        _build_both(ref, nat, x, table, u_prev, wheel, sent)
        _assert_same_buffers(ref, nat, 2e-11)
    assert 3 < beyond < 27


def _build_both(ref, nat, x, table, u_prev, wheel, sent) -> None:
    """Both kernels build the QP of the same inputs, with the same commands in flight."""
    for mpc in (ref, nat):
        mpc._sent.clear()
        mpc._sent.extend(sent.tolist())
        mpc._build(x.copy(), table, u_prev, wheel)


def _assert_same_buffers(ref, nat, rel: float) -> None:
    """Every QP buffer of the native kernel within ``rel`` (of its largest entry) of NumPy's,
    non-finite entries (unbounded rows) in the same places."""
    for name in BUFFERS:
        a, b = getattr(ref, name), getattr(nat, name)
        finite = np.isfinite(a)
        assert np.array_equal(finite, np.isfinite(b)), name
        assert np.abs(a[finite] - b[finite]).max() <= rel * np.abs(a[finite]).max(), name


@needs_native
def test_native_kernel_at_long_horizons(dlc):
    rng = np.random.default_rng(3)
    ref, nat = _pair(np=60, nc=30, delay_steps=1, actuator_tau=0.1)
    for _ in range(10):
        x, _, u_prev, wheel, sent = _random_inputs(rng, dlc, 1)
        table = dlc.sample_table(x[5] + x[1] * np.arange(2, 62) * 0.05)
        _build_both(ref, nat, x, table, u_prev, wheel, sent)
        _assert_same_buffers(ref, nat, 1e-11)


@needs_native
@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_native_and_numpy_kernels_drive_the_same_closed_loop(dlc, solver):
    x0 = np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0])
    runs = [
        simulate_bicycle(LTVMPC(MPCConfig(kernel=k, qp_solver=solver, delay_steps=1)), dlc,
                         10.0, 8.0, x0=x0)
        for k in ("python", "native")
    ]  # fmt: skip
    assert runs[0].e_lat.abs().max() > 0.01  # a manoeuvre was driven, not a straight line
    assert np.abs(runs[0].e_lat - runs[1].e_lat).max() < 1e-9
    assert np.abs(runs[0].delta - runs[1].delta).max() < 1e-9


def test_kernel_setting_is_validated():
    with pytest.raises(ValueError, match=r"kernel must be one of \('auto', 'native', 'python'\)"):
        MPCConfig(kernel="c")
    assert MPCConfig.from_dict({"kernel": "python"}).kernel == "python"


def test_without_a_compiler_auto_uses_numpy_and_native_is_refused(dlc, tmp_path, monkeypatch):
    expected = dlc.sample_table(np.linspace(-5.0, 200.0, 50))
    monkeypatch.setattr(native_kernel, "_library", None)
    monkeypatch.setattr(native_kernel, "_unavailable", None)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # nothing cached there
    monkeypatch.setenv("CC", "no-such-compiler")
    monkeypatch.setenv("PATH", str(tmp_path))
    assert "no C compiler" in native_kernel.unavailable_reason()
    mpc = LTVMPC(MPCConfig())
    assert mpc.kernel == "python" and mpc._native is None
    step = mpc.step(np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0]), dlc, 0.0)
    assert step.solved
    with pytest.raises(RuntimeError, match="kernel 'native' cannot be used: no C compiler"):
        LTVMPC(MPCConfig(kernel="native"))
    from cosim.closedloop import build_scenario
    from cosim.common.errors import ScenarioError

    with pytest.raises(ScenarioError, match="controller: kernel 'native' cannot be used: no C"):
        build_scenario(maneuver="dlc", controller={"kernel": "native"}).mpc_config()
    fresh = make_maneuver("dlc")
    assert fresh._native_path() is None
    assert np.array_equal(fresh.sample_table(np.linspace(-5.0, 200.0, 50)), expected)


@needs_native
def test_the_kernel_is_built_once_per_source(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    first = build_shared(native_kernel.SOURCE, ("-O3",))
    assert first.parent == tmp_path / "mpc-cosim" / "native"
    mtime = first.stat().st_mtime_ns
    assert build_shared(native_kernel.SOURCE, ("-O3",)) == first
    assert first.stat().st_mtime_ns == mtime
    tiny = tmp_path / "tiny.c"
    tiny.write_text("int tiny(void) { return 1; }\n")
    assert build_shared(tiny, ("-O2",)) != build_shared(tiny, ("-O0",))  # flags in the key


def _numpy_twin(path: ReferencePath) -> ReferencePath:
    twin = ReferencePath.__new__(ReferencePath)
    twin.__dict__.update(path.__dict__)
    twin._native = None  # the NumPy code
    return twin


def _paths():
    t = np.linspace(0.0, 2.0 * np.pi, 50, endpoint=False)
    yield make_maneuver("dlc")
    yield make_maneuver("circle")
    yield ReferencePath(10.0 * np.cos(t), 10.0 * np.sin(t), closed=True, window=3.0)
    yield ReferencePath([0.0, 1.0], [0.0, 0.5])


@needs_native
@pytest.mark.parametrize("path", list(_paths()), ids=lambda p: f"{p.name}-{p.length:.0f}")
def test_native_path_sampling_and_projection_equal_numpy(path):
    twin = _numpy_twin(path)
    assert path._native_path() is not None
    rng = np.random.default_rng(5)
    s = rng.uniform(-0.3 * path.length, 2.3 * path.length, 400)  # beyond the ends, laps
    assert np.array_equal(path.sample_table(s), twin.sample_table(s))
    assert [float(v) for v in path.sample(float(s[0]))] == [v.item() for v in twin.sample(s[:1])]
    for k in range(200):
        X, Y, _, _ = twin.sample(float(rng.uniform(-10.0, path.length + 10.0)))
        X, Y = X + rng.normal(0.0, 2.0), Y + rng.normal(0.0, 2.0)
        hint = None if k % 4 == 0 else float(rng.uniform(-5.0, path.length + 5.0))
        assert path.project(X, Y, hint, yaw=0.3) == twin.project(X, Y, hint, yaw=0.3)


def test_scalar_sample_keeps_array_results(dlc):
    X, Y, phi, kappa = dlc.sample(12.5)
    assert all(isinstance(v, np.ndarray) and v.shape == () for v in (X, Y, phi, kappa))
    assert [float(v) for v in dlc.sample(12.5)] == [v.item() for v in dlc.sample([12.5])]
    with pytest.raises(ValueError, match="finite"):
        dlc.sample(math.nan)


@needs_native
def test_a_path_with_its_native_binding_pickles(dlc):
    import pickle

    dlc.sample(3.0)
    copy = pickle.loads(pickle.dumps(dlc))
    assert copy._native is False  # bound again at first use
    assert np.array_equal(
        copy.sample_table(np.array([1.0, 2.0])), dlc.sample_table(np.array([1.0, 2.0]))
    )


@needs_native
def test_the_comparison_catches_a_tiny_kernel_difference(dlc):
    """Negative control: a relative change of 1e-7 in one weight fails the tolerance above."""
    ref, nat = _pair()
    nat._native._struct.q2_lat *= 1.0 + 1e-7
    x, table, u_prev, wheel, _ = _random_inputs(np.random.default_rng(1), dlc, 0)
    for mpc in (ref, nat):
        mpc._build(x.copy(), table, u_prev, wheel)
    assert np.abs(ref._h - nat._h).max() > 2e-11 * np.abs(ref._h).max()


@needs_native
def test_threads_sampling_one_path_get_their_own_rows():
    from concurrent.futures import ThreadPoolExecutor

    path = make_maneuver("dlc")
    grids = [np.linspace(k, k + 50.0, 20 + k) for k in range(8)]
    expected = [_numpy_twin(path).sample_table(g) for g in grids]
    with ThreadPoolExecutor(4) as pool:
        for _ in range(20):
            got = list(pool.map(path.sample_table, grids))
            assert all(np.array_equal(a, b) for a, b in zip(got, expected, strict=True))
