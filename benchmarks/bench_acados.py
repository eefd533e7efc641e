"""Controller step against acados (SQP-RTI, HPIPM) from Python on the same problem, side by side.

Optional: needs the ``acados`` extra (``comma-deps-acados``: acados, HPIPM, its Python template
and a CasADi for code generation) and a C compiler; without acados the script prints one line
and exits 0. It is not part of the tests.

The acados problem is ours written as an OCP:

* state ``[ydot, xdot, phi, phidot, Y, X, delta_prev]``, input the steering increment ``du``;
  dynamics the forward-Euler step (``T``) of the same 3-DOF bicycle (:mod:`controller.model`,
  checked against :func:`controller.model.bicycle_rhs` at build time) with ``delta =
  delta_prev + du``, as a discrete model (acados ``DISCRETE`` integrator);
* N = Np shooting intervals; ``du = 0`` from move Nc on (our control horizon as bounds);
  ``|du| <= ddelta_max``, ``|delta| <= delta_max`` hard;
* cost (nonlinear least squares, Gauss-Newton) ``Q_phi (phi - phi_ref)^2 + Q_lat e_lat^2``
  at every node and ``r du^2`` per move, the reference point of node k (``[X, Y, phi]_ref``)
  as stage parameters, ``e_lat`` the cross-track error as in our ``output_mode = "path"``;
* soft corridors ``|e_lat| <= e_lat_max``, ``|phi - phi_ref| <= e_phi_max`` with an L2 slack
  weight ``rho`` per node (ours: one slack shared by the horizon);
* one SQP-RTI iteration per step (preparation and feedback in one ``solve()``), the last
  solution as the next linearisation trajectory (no shift); HPIPM with partial condensing to 5
  stages and ``hpipm_mode = "SPEED"`` by default, the fastest of full/partial condensing and
  the BALANCE/SPEED modes measured here (acados's own default: partial condensing without
  reducing the stages, BALANCE).

The differences that remain: acados linearises along its own predicted trajectory (nonlinear
prediction), ours once at the current state (LTV, paper Eq. 4-8); slack per node against one
slack; HPIPM's interior point against DAQP's active set.

Both controllers are driven over the same states: one closed loop of ``LTVMPC`` against the
nonlinear bicycle (RK4, 10 substeps, as ``bench_controller.py``) on the 36 km/h double lane
change is recorded, then all replay it step by step from the recorded state, progress and
previous command, the order rotating every step, for ``--repeats`` passes. Timed per step from
Python: ours ``LTVMPC.step``; acados the same reference sampling (``sample_table``), setting x0
and the N + 1 stage parameters, ``solve()`` and reading the first increment, through the
default ctypes wrapper (``AcadosOcpSolver``) and the compiled Cython one
(``AcadosOcpSolverCython``). Printed per horizon: median, p95, the ratio to ours, acados's own C
time of ``solve()`` (its ``time_tot``: the floor of any Python wrapper), and the largest
difference of the steering commands from ours.

    python benchmarks/bench_acados.py [--steps 400] [--repeats 3] [--interfaces ctypes,cython]
        [--qp-solver partial|full] [--hpipm-mode SPEED] [--cond-n 5] [--no-corridors]
        [--build-dir DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import json
import math
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from controller import LTVMPC, MPCConfig, ReferencePath, make_maneuver, wrap_angle
from controller.model import bicycle_rhs
from controller.simulate import bicycle_plant_rhs

HORIZONS = ((20, 5), (60, 30))
SPEED_MPS = 10.0
QP_SOLVERS = {"full": "FULL_CONDENSING_HPIPM", "partial": "PARTIAL_CONDENSING_HPIPM"}
HPIPM_MODES = ("BALANCE", "SPEED", "SPEED_ABS", "ROBUST")


@dataclass(frozen=True)
class AcadosQP:
    """QP settings of the acados solver.

    Attributes:
        solver: ``"full"`` or ``"partial"`` condensing HPIPM.
        hpipm_mode: HPIPM's preset (acados's default is ``"BALANCE"``).
        cond_n: stages after partial condensing (``None``: N, no condensing).
        corridors: soft output corridors as ours (``False``: bounds only, for both).
    """

    solver: str = "partial"
    hpipm_mode: str = "SPEED"
    cond_n: int | None = 5
    corridors: bool = True

    @property
    def tag(self) -> str:
        cond = f"_{self.cond_n}" if self.solver == "partial" and self.cond_n else ""
        return f"{self.solver}{cond}_{self.hpipm_mode.lower()}"


def acados_available() -> bool:
    """The acados package (``comma-deps-acados``) with its Python template."""
    return importlib.util.find_spec("acados") is not None and (
        importlib.util.find_spec("acados.acados_template") is not None
    )


def acados_root(build_dir: Path) -> Path:
    """A directory laid out as an acados source tree (``include``, ``lib``, ``bin``,
    ``interfaces/acados_template/acados_template``) linking to the installed package, which
    keeps them under ``acados/install`` and ``acados/acados_template``; the generated Makefile
    and the Cython build look for that layout."""
    import acados

    root = build_dir / "acados_root"
    links = {
        root / "lib": Path(acados.LIB_DIR),
        root / "bin": Path(acados.BIN_DIR),
        root / "interfaces" / "acados_template" / "acados_template": Path(acados.TEMPLATE_DIR),
    }
    # include is a real directory: the build reaches the template through include/..
    for entry in Path(acados.INCLUDE_DIR).iterdir():
        links[root / "include" / entry.name] = entry
    for link, target in links.items():
        link.parent.mkdir(parents=True, exist_ok=True)
        if not link.exists():
            link.symlink_to(target, target_is_directory=target.is_dir())
    return root


def preload_libraries() -> None:
    """Load the package's shared libraries globally: ``libacados.so`` names its dependencies
    without a run path, so the dynamic loader finds them only when already loaded."""
    import ctypes

    import acados

    lib_dir = Path(acados.LIB_DIR)
    for pattern in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so*", "libacados.so"):
        found = sorted(lib_dir.glob(pattern))
        if not found:
            raise OSError(f"acados installation incomplete: no {pattern} in {lib_dir}")
        ctypes.CDLL(str(found[-1]), mode=ctypes.RTLD_GLOBAL)  # the versioned name asked for


def bicycle_rhs_casadi(x: Any, delta: Any, cfg: MPCConfig) -> Any:
    """CasADi copy of :func:`controller.model.bicycle_rhs` (same equations and parameters)."""
    import casadi as ca

    p = cfg.vehicle
    vy, vx, phi, r = x[0], x[1], x[2], x[3]
    fyf = 2.0 * p.Ccf * (delta - (vy + p.lf * r) / vx)
    fyr = 2.0 * p.Ccr * ((p.lr * r - vy) / vx)
    fx_long = 2.0 * (p.Clf * p.sf + p.Clr * p.sr)
    return ca.vertcat(
        -vx * r + (fyf + fyr) / p.m,
        vy * r + (fx_long + p.front_force_x_sign * fyf * delta) / p.m,
        r,
        (p.lf * fyf - p.lr * fyr) / p.Iz,
        vx * ca.sin(phi) + vy * ca.cos(phi),
        vx * ca.cos(phi) - vy * ca.sin(phi),
    )


def _check_model(cfg: MPCConfig) -> None:
    """The CasADi model equals ``bicycle_rhs`` at random states (guards the copy)."""
    import casadi as ca

    x, d = ca.SX.sym("x", 6), ca.SX.sym("d")
    fun = ca.Function("f", [x, d], [bicycle_rhs_casadi(x, d, cfg)])
    rng = np.random.default_rng(0)
    for _ in range(20):
        xs = rng.normal(size=6) * [1.0, 2.0, 1.0, 0.5, 5.0, 5.0] + [0.0, 10.0, 0, 0, 0, 0]
        ds = float(rng.normal() * 0.1)
        err = np.max(np.abs(np.asarray(fun(xs, ds)).ravel() - bicycle_rhs(xs, ds, cfg.vehicle)))
        if err > 1e-9 * (1.0 + np.max(np.abs(bicycle_rhs(xs, ds, cfg.vehicle)))):
            raise RuntimeError(f"CasADi bicycle model differs from bicycle_rhs by {err:g}")


def build_ocp(cfg: MPCConfig, build_dir: Path, qp: AcadosQP, cython: bool) -> tuple[str, str, int]:
    """Generate and compile our steering OCP for acados (the Cython wrapper too if asked);
    returns ``(json file, code directory, N)`` for :func:`open_solvers`."""
    root = acados_root(build_dir)
    os.environ["ACADOS_SOURCE_DIR"] = str(root)
    os.environ["ACADOS_PYTHON_INTERFACE_PATH"] = str(
        root / "interfaces" / "acados_template" / "acados_template"
    )
    preload_libraries()
    import casadi as ca
    from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver

    _check_model(cfg)
    n = cfg.np
    corridors = qp.corridors and (cfg.e_lat_max is not None or cfg.e_phi_max is not None)
    name = f"steer_{n}_{cfg.nc}_{qp.tag}{'' if corridors else '_hard'}"
    x, du, p = ca.SX.sym("x", 7), ca.SX.sym("du"), ca.SX.sym("p", 3)  # p: [X, Y, phi]_ref
    delta = x[6] + du
    e_phi = x[2] - p[2]
    e_lat = ca.cos(p[2]) * (x[4] - p[1]) - ca.sin(p[2]) * (x[5] - p[0])
    model = AcadosModel()
    model.name = name
    model.x, model.u, model.p = x, du, p
    model.disc_dyn_expr = ca.vertcat(x[:6] + cfg.T * bicycle_rhs_casadi(x, delta, cfg), delta)
    model.cost_y_expr = ca.vertcat(e_phi, e_lat, du)
    model.cost_y_expr_e = ca.vertcat(e_phi, e_lat)

    ocp = AcadosOcp()
    ocp.model = model
    ocp.code_export_directory = str(build_dir / f"c_{name}")
    ocp.dims.N = n
    ocp.parameter_values = np.zeros(3)
    scale = 1.0 / (2.0 * cfg.r)  # cost / (2 r): the same minimiser, weights near 1
    q_phi, q_lat = cfg.q
    cost = ocp.cost
    cost.cost_type = cost.cost_type_e = "NONLINEAR_LS"
    cost.W = 2.0 * scale * np.diag([q_phi, q_lat, cfg.r])
    cost.W_e = 2.0 * scale * np.diag([q_phi, q_lat])
    cost.yref, cost.yref_e = np.zeros(3), np.zeros(2)
    con = ocp.constraints
    con.constr_type = con.constr_type_e = "BGH"
    con.x0 = np.array([0.0, SPEED_MPS, 0.0, 0.0, 0.0, 0.0, 0.0])
    con.idxbu = np.array([0])
    con.lbu, con.ubu = np.array([-cfg.ddelta_max]), np.array([cfg.ddelta_max])
    con.idxbx = con.idxbx_e = np.array([6])
    con.lbx = con.lbx_e = np.array([-cfg.delta_max])
    con.ubx = con.ubx_e = np.array([cfg.delta_max])
    if corridors:
        bound = np.array([cfg.e_phi_max or 1e9, cfg.e_lat_max or 1e9])
        model.con_h_expr = model.con_h_expr_e = ca.vertcat(e_phi, e_lat)
        con.lh = con.lh_e = -bound
        con.uh = con.uh_e = bound
        con.idxsh = con.idxsh_e = np.array([0, 1])
        z = 2.0 * scale * cfg.rho * np.ones(2)
        cost.Zl = cost.Zu = cost.Zl_e = cost.Zu_e = z
        cost.zl = cost.zu = cost.zl_e = cost.zu_e = np.zeros(2)

    opts = ocp.solver_options
    opts.tf = n * cfg.T
    opts.integrator_type = "DISCRETE"
    opts.nlp_solver_type = "SQP_RTI"
    opts.hessian_approx = "GAUSS_NEWTON"
    opts.qp_solver = QP_SOLVERS[qp.solver]
    opts.hpipm_mode = qp.hpipm_mode
    if qp.solver == "partial":
        opts.qp_solver_cond_N = qp.cond_n or n
    opts.print_level = 0

    json_file = str(build_dir / f"{name}.json")
    env_path = os.environ.get("PATH", "")
    os.environ["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env_path  # `cython`
    cwd = os.getcwd()
    os.chdir(build_dir)  # acados writes a helper file into the working directory
    try:
        AcadosOcpSolver.generate(ocp, json_file=json_file)
        AcadosOcpSolver.build(ocp.code_export_directory, with_cython=cython, verbose=False)
    finally:
        os.chdir(cwd)
        os.environ["PATH"] = env_path
    return json_file, ocp.code_export_directory, n


def open_solvers(built: tuple[str, str, int], interfaces: list[str]) -> dict[str, object]:
    """One solver object per wrapper on the compiled code: ``"ctypes"`` is
    ``AcadosOcpSolver`` (the default wrapper), ``"cython"`` ``AcadosOcpSolverCython``."""
    from acados.acados_template import AcadosOcpSolver

    json_file, code_dir, n = built
    out: dict[str, object] = {}
    if "ctypes" in interfaces:
        out["ctypes"] = AcadosOcpSolver(None, json_file=json_file, build=False, generate=False)
    if "cython" in interfaces:
        lib = next(Path(code_dir).glob("acados_ocp_solver_pyx*.so"))
        # loaded by file (two horizons in one process each have their own extension module)
        spec = importlib.util.spec_from_file_location("acados_ocp_solver_pyx", lib)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        with open(json_file) as f:
            model_name = json.load(f)["model"]["name"]
        out["cython"] = module.AcadosOcpSolverCython(model_name, "SQP_RTI", n)
    return out


class AcadosSteering:
    """Steering commands from one acados solver of :func:`build_ocp`'s OCP: per step the
    reference sampling, x0, N + 1 stage parameters, one ``solve()`` (SQP-RTI) and ``u0``.

    Args:
        cfg: our controller settings the OCP was built from.
        solver: ``AcadosOcpSolver`` or ``AcadosOcpSolverCython``.
    """

    def __init__(self, cfg: MPCConfig, solver: object) -> None:
        self.cfg, self.solver, self.n = cfg, solver, cfg.np
        for k in range(cfg.nc, cfg.np):  # our control horizon: the command held after nc moves
            solver.constraints_set(k, "lbu", np.zeros(1))
            solver.constraints_set(k, "ubu", np.zeros(1))
        self._t_ref = np.arange(cfg.np + 1) * cfg.T
        self._x0 = np.empty(7)

    def reset(self, state: np.ndarray, delta_prev: float) -> None:
        """Initial guess: the state held at every node, zero increments."""
        x0 = np.append(state, delta_prev)
        for k in range(self.n + 1):
            self.solver.set(k, "x", x0)
        for k in range(self.n):
            self.solver.set(k, "u", np.zeros(1))

    def step(self, state: np.ndarray, path: ReferencePath, s0: float, delta_prev: float) -> float:
        """Steering command [rad] for ``state`` (our layout) at progress ``s0`` [m]."""
        cfg, solver, x0 = self.cfg, self.solver, self._x0
        ref = path.sample_table(s0 + state[1] * self._t_ref)
        x0[:6] = state
        x0[2] = ref[0, 2] + wrap_angle(state[2] - ref[0, 2])
        x0[1] = max(state[1], cfg.v_min)
        x0[6] = delta_prev
        solver.set(0, "lbx", x0)
        solver.set(0, "ubx", x0)
        ref = np.ascontiguousarray(ref[:, :3])
        for k in range(self.n + 1):
            solver.set(k, "p", ref[k])
        status = solver.solve()
        if status not in (0, 2):  # 2: iteration limit, the normal exit of one RTI iteration
            raise RuntimeError(f"acados solve() returned status {status}")
        du = float(solver.get(0, "u")[0])
        return min(max(delta_prev + du, -cfg.delta_max), cfg.delta_max)

    def solve_time_s(self) -> float:
        """acados's own CPU time of the last ``solve()`` (C only, no Python) [s]."""
        return float(np.ravel(self.solver.get_stats("time_tot"))[0])


def closed_loop(
    cfg: MPCConfig, steps: int, steer: Callable[[np.ndarray, ReferencePath, float, float], float]
) -> tuple[ReferencePath, list[tuple], float]:
    """A steering law ``steer(state, path, s0, delta_prev) -> delta`` against the RK4 bicycle
    on the DLC from X = 0: the path, ``(state, s0, delta_prev, delta)`` per step and the
    largest |lateral error| [m]."""
    path = make_maneuver("dlc", x_end=40.0 + SPEED_MPS * steps * cfg.T)
    s = path.project(0.0, 0.0).s
    X, Y, phi, _ = (float(v) for v in path.sample(s))
    x = np.array([0.0, SPEED_MPS, phi, 0.0, Y, X])
    h, p, out, delta, lat = cfg.T / 10, cfg.vehicle, [], 0.0, 0.0
    for _ in range(steps):
        proj = path.project(x[5], x[4], s)
        s, lat = proj.s, max(lat, abs(proj.lateral_error))
        delta_prev, delta = delta, steer(x, path, s, delta)
        out.append((x.copy(), s, delta_prev, delta))
        for _ in range(10):
            k1 = bicycle_plant_rhs(0, x, delta, p)
            k2 = bicycle_plant_rhs(0, x + h / 2 * k1, delta, p)
            k3 = bicycle_plant_rhs(0, x + h / 2 * k2, delta, p)
            k4 = bicycle_plant_rhs(0, x + h * k3, delta, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return path, out, lat


def ours_steer(cfg: MPCConfig) -> Callable[[np.ndarray, ReferencePath, float, float], float]:
    """``LTVMPC`` as a steering law for :func:`closed_loop`."""
    mpc = LTVMPC(cfg)
    return lambda x, path, s0, delta_prev: mpc.step(x, path, s0, delta_prev=delta_prev).delta


def side_by_side(
    cfg: MPCConfig,
    acados: dict[str, AcadosSteering],
    path: ReferencePath,
    record: list[tuple],
    repeats: int,
) -> dict[str, dict[str, np.ndarray]]:
    """Replay ``record`` through ours and each acados solver, the order rotating every step;
    per controller the wall times of all steps [s] and the commands of the last pass [rad]
    (and for acados its own C time per step [s])."""
    mpc = LTVMPC(cfg)
    names = ["ours", *acados]
    wall = {name: [] for name in names}
    c_time = {name: [] for name in acados}
    delta = {name: np.empty(len(record)) for name in names}
    for _ in range(repeats):
        mpc.reset()
        for ac in acados.values():
            ac.reset(record[0][0], record[0][2])
        for k, (x, s0, delta_prev, _) in enumerate(record):
            for i in range(len(names)):
                name = names[(k + i) % len(names)]
                if name == "ours":
                    t0 = time.perf_counter()
                    delta[name][k] = mpc.step(x, path, s0, delta_prev=delta_prev).delta
                    wall[name].append(time.perf_counter() - t0)
                else:
                    ac = acados[name]
                    t0 = time.perf_counter()
                    delta[name][k] = ac.step(x, path, s0, delta_prev)
                    wall[name].append(time.perf_counter() - t0)
                    c_time[name].append(ac.solve_time_s())
    return {
        name: {
            "wall": np.array(wall[name]),
            "delta": delta[name],
            **({"c_time": np.array(c_time[name])} if name in c_time else {}),
        }
        for name in names
    }


def rti_convergence(
    ac: AcadosSteering, path: ReferencePath, record: list[tuple], k: int, more: int = 5
) -> float:
    """Replay ``record`` up to step ``k``, then run ``more`` further RTI iterations on that
    step's problem: how far [rad] the command moves (0 when one iteration had converged)."""
    ac.reset(record[0][0], record[0][2])
    for x, s0, delta_prev, _ in record[: k + 1]:
        delta = ac.step(x, path, s0, delta_prev)
    for _ in range(more):
        ac.solver.solve()
    du = float(ac.solver.get(0, "u")[0])
    return abs(min(max(delta_prev + du, -ac.cfg.delta_max), ac.cfg.delta_max) - delta)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--interfaces", default="ctypes,cython",
                        help="acados Python wrappers to time, comma-separated")  # fmt: skip
    parser.add_argument("--qp-solver", choices=sorted(QP_SOLVERS), default="partial")
    parser.add_argument("--hpipm-mode", choices=HPIPM_MODES, default="SPEED")
    parser.add_argument("--cond-n", type=int, default=5,
                        help="partial condensing: stages after it")  # fmt: skip
    parser.add_argument("--no-corridors", action="store_true",
                        help="both without the soft output corridors")  # fmt: skip
    parser.add_argument("--build-dir", help="keep the generated solvers here (default: a temp dir)")
    args = parser.parse_args()
    if not acados_available():
        print("acados is not installed (pip install 'mpc-cosim[acados]'): nothing to compare")
        return 0
    for name in ("steps", "repeats", "cond_n"):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    interfaces = [name.strip() for name in args.interfaces.split(",") if name.strip()]
    bad = sorted(set(interfaces) - {"ctypes", "cython"})
    if bad or not interfaces:
        parser.error(f"--interfaces takes ctypes and/or cython, got {args.interfaces!r}")
    if "cython" in interfaces and importlib.util.find_spec("Cython") is None:
        print("Cython is not installed: timing the ctypes wrapper only")
        interfaces = [name for name in interfaces if name != "cython"]
        if not interfaces:
            return 0
    qp = AcadosQP(args.qp_solver, args.hpipm_mode, args.cond_n, not args.no_corridors)
    with tempfile.TemporaryDirectory(prefix="acados_") as tmp:
        build = Path(args.build_dir or tmp).resolve()
        build.mkdir(parents=True, exist_ok=True)
        cases = []
        for np_, nc in HORIZONS:
            cfg = MPCConfig(np=np_, nc=nc)
            if args.no_corridors:
                cfg = replace(cfg, e_lat_max=None, e_phi_max=None)
            t0 = time.perf_counter()
            log = io.StringIO()
            try:  # acados prints its CasADi version warning and build notes to stdout
                with contextlib.redirect_stdout(log):
                    built = build_ocp(cfg, build, qp, "cython" in interfaces)
                    solvers = open_solvers(built, interfaces)
            except Exception:
                print(log.getvalue(), file=sys.stderr)
                raise
            build_s = time.perf_counter() - t0
            acados = {f"acados {k}": AcadosSteering(cfg, v) for k, v in solvers.items()}
            path, record, lat_ours = closed_loop(cfg, args.steps, ours_steer(cfg))
            first = next(iter(acados.values()))
            first.reset(record[0][0], 0.0)
            lat_acados = closed_loop(cfg, args.steps, first.step)[2]
            cases.append((cfg, acados, path, record, build_s, (lat_ours, lat_acados)))
        _report(args, qp, cases)
    return 0


def _report(args: argparse.Namespace, qp: AcadosQP, cases: list[tuple]) -> None:
    cfg0 = cases[0][0]
    cond = f" cond_N {qp.cond_n}" if qp.cond_n and qp.solver == "partial" else ""
    kernel = getattr(LTVMPC(cfg0), "kernel", None)  # which step kernel ran, where reported
    ours = cfg0.qp_solver + (f", {kernel} kernel" if kernel else "")
    print(
        f"{args.steps} steps x {args.repeats} passes, T = {cfg0.T} s, DLC "
        f"{SPEED_MPS * 3.6:.0f} km/h, corridors {'on' if qp.corridors else 'off'}; ours "
        f"LTVMPC ({ours}); acados SQP-RTI (1 iteration), {QP_SOLVERS[qp.solver]}"
        f"{cond}, hpipm_mode {qp.hpipm_mode}; "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average "
        f"{os.getloadavg()[0]:.2f}"
    )
    header = (
        f"{'Np/Nc':>6} {'controller':<15} {'median ms':>9} {'p95 ms':>8} {'/ ours':>7} "
        f"{'C solve ms':>10} {'|d - ours| deg: max':>20} {'median':>8}"
    )
    print(header)
    for cfg, acados, path, record, build_s, lat in cases:
        res = side_by_side(cfg, acados, path, record, args.repeats)
        ours_med = float(np.median(res["ours"]["wall"]))
        for name, r in res.items():
            wall = r["wall"] * 1e3
            c_ms = f"{np.median(r['c_time']) * 1e3:10.3f}" if "c_time" in r else f"{'':>10}"
            diff = np.degrees(np.abs(r["delta"] - res["ours"]["delta"]))
            print(
                f"{cfg.np:>3}/{cfg.nc:<2} {name:<15} {np.median(wall):9.3f} "
                f"{np.quantile(wall, 0.95):8.3f} {np.median(wall) / (ours_med * 1e3):7.2f} "
                f"{c_ms} {diff.max():20.4f} {np.median(diff):8.4f}"
            )
        big = math.degrees(float(np.max(np.abs(res["ours"]["delta"]))))
        name, first = next(iter(acados.items()))
        worst = int(np.argmax(np.abs(res[name]["delta"] - res["ours"]["delta"])))
        moved = math.degrees(rti_convergence(first, path, record, worst))
        print(
            f"{'':>6} max |delta| {big:.2f} deg; at the step of the largest difference 5 more "
            f"RTI iterations move acados's command by {moved:.2e} deg\n"
            f"{'':>6} closed loop max |e_lat| ours {lat[0]:.4f} m, acados {lat[1]:.4f} m; "
            f"acados generate + build {build_s:.1f} s"
        )


if __name__ == "__main__":
    sys.exit(main())
