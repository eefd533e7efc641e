"""Controller step time (reference sampling + linearise + condense + QP build + solve), with
the floor measured in the same run.

Each case runs the MPC in closed loop with the nonlinear 3-DOF bicycle (RK4, 10 substeps a
sample) for ``--steps`` controller steps from X = 0 on the double lane change, and times every
``LTVMPC.step`` call from outside (perf_counter). Repeats are interleaved across the cases
(case 1, case 2, ..., case 1, ...) so that a change of machine load hits all cases alike; the
closed loop is deterministic, so every repeat solves the same QP sequence. Median and 95th
percentile are over all timed steps.

Floor: the QPs of one run are recorded and solved again by a bare ``daqp.solve`` call on the
assembled dense QP (no Python of this project around it), each QP as often as the step was
timed; ``step / floor`` is the ratio of the medians, both measured in this run. With the
native kernel and DAQP the step is one C call (``controller/native/mpc_step.c``): the
``C solve`` column is the median time of DAQP inside it (measured in C), ``C step`` that of
the whole C step. With ``--check`` the recorded QPs are also compared with that exact
solution (largest difference of the first steering increment).

Summary lines give, from the same run, the step against its floor at 20/5 and 60/30 (target
<= 2), the native (C) step against the NumPy one (``kernel = "python"``; the cases without
that label use the default, native where a C compiler is found: see the ``kernel`` column),
DAQP against OSQP, the actuator model (``actuator_tau = 0.2``) against the plain model, and the
default calibrated controller of the shipped plant (saturating tyres, ZOH, its actuator
model, 30 deg) against the paper's.

    python benchmarks/bench_controller.py [--steps 400] [--repeats 3] [--check] [--csv out.csv]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time

import daqp
import numpy as np
import pandas as pd

from controller import LTVMPC, MPCConfig, make_maneuver
from controller.qp_record import RecordedQP, record_qps
from controller.simulate import bicycle_plant_rhs
from cosim.closedloop import build_scenario

HORIZONS = ((12, 3), (20, 5), (35, 5), (60, 30))


def timed_closed_loop(
    cfg: MPCConfig, speed: float, steps: int, record: bool = False
) -> dict[str, np.ndarray]:
    """Closed loop with an RK4 plant (10 substeps per sample); times only ``mpc.step``.
    With ``record`` every QP is kept (``"qps"``; timings then void)."""
    path = make_maneuver("dlc", x_end=40.0 + speed * steps * cfg.T)
    s = path.project(0.0, 0.0).s
    X, Y, phi, _ = (float(v) for v in path.sample(s))
    x = np.array([0.0, speed, phi, 0.0, Y, X])
    mpc = LTVMPC(cfg)
    qps = record_qps(mpc) if record else []
    wall, qp, iters, lat, c_step = (np.empty(steps) for _ in range(5))
    h = cfg.T / 10
    p = cfg.vehicle
    for k in range(steps):
        proj = path.project(x[5], x[4], s)
        s = proj.s
        t0 = time.perf_counter()
        step = mpc.step(x, path, s)
        wall[k] = time.perf_counter() - t0
        qp[k], iters[k], lat[k] = step.solve_time_s, step.iterations, proj.lateral_error
        c_step[k] = mpc._c.views["output"][6] if mpc._c is not None else np.nan
        for _ in range(10):  # classic RK4, steering held (an ideal actuator)
            k1 = bicycle_plant_rhs(0, x, step.delta, p)
            k2 = bicycle_plant_rhs(0, x + h / 2 * k1, step.delta, p)
            k3 = bicycle_plant_rhs(0, x + h / 2 * k2, step.delta, p)
            k4 = bicycle_plant_rhs(0, x + h * k3, step.delta, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return {
        "wall": wall, "qp": qp, "iters": iters, "lat": lat, "failures": mpc.failures,
        "kernel": mpc.kernel if mpc._c is None else "C step", "c_step": c_step, "qps": qps,
    }  # fmt: skip


def bare_daqp_median_s(record: list[RecordedQP], repeats: int) -> float:
    """Median wall time of a bare ``daqp.solve`` over the recorded QPs (simple bounds first,
    as the controller passes them), each QP timed ``repeats`` times: the same statistic as
    the step median."""
    problems = [(r.H, r.f, *r.general) for r in record]
    times = []
    for _ in range(repeats):
        for h, f, general, up, lo in problems:
            t0 = time.perf_counter()
            daqp.solve(h, f, general, up, lo)
            times.append(time.perf_counter() - t0)
    return float(np.median(times))


def exact_first_move_error(record: list[RecordedQP]) -> tuple[float, float]:
    """Largest |du0 - du0(exact)| against a separate DAQP solve, and the largest constraint
    violation of the controller's solutions."""
    err, viol = 0.0, 0.0
    for h, f, a, lo, up, x in record:
        if x is None:
            continue
        x_ref, _, flag, _ = daqp.solve(h, f, a, np.minimum(up, 1e30), np.maximum(lo, -1e30))
        if flag != 1:
            raise RuntimeError(f"DAQP failed (exit flag {flag})")
        err = max(err, abs(x[0] - x_ref[0]))
        ax = a @ x
        viol = max(viol, float(np.max(ax - up)), float(np.max(lo - ax)))
    return err, viol


def cases() -> list[tuple[str, float, MPCConfig]]:
    out = []
    # the default controller of the shipped plant: saturating tyres, ZOH, actuator model
    calibrated = build_scenario(controller_model="auto").mpc_config()
    for solver in ("daqp", "osqp"):
        for np_, nc in HORIZONS:
            out.append((f"dlc 36 km/h {solver}", 10.0, MPCConfig(np=np_, nc=nc, qp_solver=solver)))
    for np_, nc in HORIZONS:
        out.append(("dlc 36 km/h daqp, NumPy kernel", 10.0,
                    MPCConfig(np=np_, nc=nc, kernel="python")))  # fmt: skip
    for np_, nc in ((20, 5), (60, 30)):
        out.append(("dlc 36 km/h daqp actuator 0.2 s", 10.0,
                    MPCConfig(np=np_, nc=nc, actuator_tau=0.2)))  # fmt: skip
        out.append(("dlc 36 km/h daqp zoh", 10.0,
                    MPCConfig(np=np_, nc=nc, discretization="zoh")))  # fmt: skip
        out.append(("dlc 36 km/h osqp direct QP", 10.0,
                    MPCConfig(np=np_, nc=nc, qp_solver="osqp", whiten=False)))  # fmt: skip
        out.append(("dlc 36 km/h daqp calibrated", 10.0,
                    dataclasses.replace(calibrated, np=np_, nc=nc)))  # fmt: skip
    for solver in ("daqp", "osqp"):
        for np_, nc in HORIZONS:
            out.append((f"dlc 54 km/h, 2.5 deg {solver}", 15.0,
                        MPCConfig.paper_bounds(np=np_, nc=nc, qp_solver=solver)))  # fmt: skip
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--check", action="store_true", help="compare with the exact QP optimum")
    parser.add_argument("--only", help="run only the cases whose label contains this text")
    parser.add_argument("--csv", help="write the table to this CSV file")
    args = parser.parse_args()

    todo = [c for c in cases() if args.only is None or args.only in c[0]]
    runs: list[list[dict]] = [[] for _ in todo]
    for _ in range(args.repeats):  # interleaved: each repeat visits every case once
        for i, (_, speed, cfg) in enumerate(todo):
            runs[i].append(timed_closed_loop(cfg, speed, args.steps))
    rows = []
    for (label, speed, cfg), case_runs in zip(todo, runs, strict=True):
        wall = np.concatenate([r["wall"] for r in case_runs]) * 1e3
        qp = np.concatenate([r["qp"] for r in case_runs]) * 1e3
        c_step = np.concatenate([r["c_step"] for r in case_runs]) * 1e3
        record = timed_closed_loop(cfg, speed, args.steps, record=True)["qps"]
        floor = bare_daqp_median_s(record, args.repeats) * 1e3
        extra = {}
        if args.check:
            err, viol = exact_first_move_error(record)
            extra = {"max |du0 - exact|": err, "max violation": viol}
        iters = case_runs[0]["iters"]
        rows.append(
            {
                "case": label,
                "Np/Nc": f"{cfg.np}/{cfg.nc}",
                "kernel": case_runs[0]["kernel"],
                "step median ms": np.median(wall),
                "step p95 ms": np.quantile(wall, 0.95),
                "qp median ms": np.median(qp),
                "C step ms": np.median(c_step),
                "floor ms": floor,
                "step/floor": np.median(wall) / floor,
                "repeat medians ms": " ".join(
                    f"{np.median(r['wall']) * 1e3:.3f}" for r in case_runs
                ),
                "iters med/max": f"{np.median(iters):g}/{int(iters.max())}",
                "failures": case_runs[0]["failures"],
                "max |e_lat| m": np.abs(case_runs[0]["lat"]).max(),
                **extra,
            }
        )
    table = pd.DataFrame(rows)
    print(
        f"{args.steps} steps x {args.repeats} interleaved repeats per case; T = 0.05 s; "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    with pd.option_context("display.width", 250, "display.max_columns", 20):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    _ratios(table)
    if args.csv:
        table.to_csv(args.csv, index=False)


def _ratios(table: pd.DataFrame) -> None:
    """Same-run ratios of step medians: step / floor (target <= 2), native / NumPy kernel,
    DAQP / OSQP, actuator / plain."""
    by_case = table.set_index(["case", "Np/Nc"])
    med = by_case["step median ms"]
    for horizon in ("20/5", "60/30"):
        key = ("dlc 36 km/h daqp", horizon)
        if key in med:
            ratio = by_case.loc[key, "step/floor"]
            print(f"{horizon}: controller step / bare daqp.solve = {ratio:.2f} (target <= 2)")
    for horizon in ("20/5", "60/30"):
        pairs = (
            ("C step / NumPy step", "dlc 36 km/h daqp", "dlc 36 km/h daqp, NumPy kernel"),
            ("daqp / osqp", "dlc 36 km/h daqp", "dlc 36 km/h osqp"),
            ("actuator 0.2 s / plain", "dlc 36 km/h daqp actuator 0.2 s", "dlc 36 km/h daqp"),
            ("calibrated / paper", "dlc 36 km/h daqp calibrated", "dlc 36 km/h daqp"),
        )
        for name, num, den in pairs:
            if (num, horizon) in med and (den, horizon) in med:
                ratio = med[(num, horizon)] / med[(den, horizon)]
                print(f"{horizon}: step median {name} = {ratio:.2f}")


if __name__ == "__main__":
    main()
