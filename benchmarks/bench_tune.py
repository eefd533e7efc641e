"""Horizon tuning benchmarks (issue 5).

1. ``timing``: wall time of one ISSA tuning (population 30, 50 iterations) of the 36 km/h
   double lane change from an empty store, with 1 and 2 local workers.
2. ``optimum``: for each manoeuvre and speed, ISSA's best fitness against the true optimum of
   the whole (Np, Nc) grid, both through one store (run ``cosim grid`` first, e.g. with
   ``--store S --out docs/results/grid_<maneuver>_<speed>kmh``).

    python benchmarks/bench_tune.py timing
    python benchmarks/bench_tune.py grid-rate      # grid cells/s, 1 vs 2 workers, 3 rounds
    python benchmarks/bench_tune.py engine-rate    # the same without CPU: sleeping cells
    python benchmarks/bench_tune.py optimum --store S --grids docs/results
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from cosim import horizons  # names load on first use: the workers re-import this script
from cosim.tuning import HorizonSpace

SPACE = HorizonSpace((5, 60), (1, 30))


def timing() -> None:
    study = horizons.study_from_options(base=None, maneuvers=["dlc"], speeds_kmh=[36.0])
    print("| workers | wall time (s) | simulations | evaluations/s | best Np, Nc | fitness |")
    print("|---:|---:|---:|---:|---|---:|")
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            r = horizons.run_tune(study, SPACE, out_dir=tmp, store_path=Path(tmp) / "s.sqlite",
                         workers=workers, show_progress=False)  # fmt: skip
        print(f"| {workers} | {r.wall_time_s:.1f} | {r.simulations} | "
              f"{r.simulations / r.wall_time_s:.2f} | {r.best_np}, {r.best_nc} | "
              f"{r.best_fitness:.6f} |")  # fmt: skip


def grid_rate(
    repeats: int = 3, np_range: tuple[int, int] = (10, 29), nc_range: tuple[int, int] = (1, 2)
) -> None:
    """Grid cells per second from an empty store with 1 and 2 workers, runs interleaved.

    ``command``: the whole ``run_grid`` (workers' start, evaluations, store, grid.csv and the
    heatmap); ``evaluation``: the same objective without the outputs. Each line prints the
    2-worker rate over twice the 1-worker rate of the same round, and the workers' busy share
    (time inside the closed-loop runs / (workers x wall time)): the engine's idle time, which
    other load on the machine changes little, while the rates themselves drop with it. The
    last lines give the medians."""
    import os
    import statistics

    from cosim.horizons.study import open_objective
    from cosim.tuning import evaluate_grid

    study = horizons.study_from_options(base=None, maneuvers=["dlc"], speeds_kmh=[36.0])
    space = HorizonSpace(np_range, nc_range)
    cells = len(space)
    ratios: dict[str, list[float]] = {"command": [], "evaluation": []}
    shares: dict[str, list[float]] = {"command": [], "evaluation": []}
    for round_ in range(1, repeats + 1):
        for kind in ratios:
            rates, busy = {}, {}
            for workers in (1, 2):
                with tempfile.TemporaryDirectory() as tmp:
                    store = Path(tmp) / "s.sqlite"
                    t0 = time.perf_counter()
                    if kind == "command":
                        df = horizons.run_grid(study, space, out_dir=tmp, store_path=store,
                                      workers=workers, show_progress=False)  # fmt: skip
                    else:
                        with open_objective(study, space, store_path=store, workers=workers,
                                            scheduler=None) as objective:  # fmt: skip
                            df = evaluate_grid(space.np_range, space.nc_range, objective)
                    wall = time.perf_counter() - t0
                rates[workers] = cells / wall
                busy[workers] = df.wall_time_s.sum() / (workers * wall)
            ratios[kind].append(rates[2] / (2 * rates[1]))
            shares[kind].append(busy[2] / busy[1])
            print(f"round {round_}, {kind}: {cells} cells, 1 worker {rates[1]:.2f} cells/s "
                  f"(busy {busy[1]:.3f}), 2 workers {rates[2]:.2f} cells/s (busy {busy[2]:.3f}); "
                  f"rate ratio {ratios[kind][-1]:.3f}, busy-share ratio {shares[kind][-1]:.3f} "
                  f"(load average {os.getloadavg()[0]:.1f})", flush=True)  # fmt: skip
    for kind in ratios:
        for name, values in (("2-worker rate / (2 x 1-worker rate)", ratios[kind]),
                             ("busy share 2 workers / 1 worker", shares[kind])):  # fmt: skip
            each = ", ".join(f"{v:.3f}" for v in values)
            print(f"{kind}: {name}, median of {repeats} = {statistics.median(values):.3f} "
                  f"({each})")  # fmt: skip


def grid_like_task(candidate: dict) -> object:
    """A stand-in for a grid cell that needs no CPU: sleeps 0.1 + 0.01 Np s (0.2-0.39 s)."""
    from cosim.tuning import Evaluation

    time.sleep(0.1 + 0.01 * candidate["np"])
    return Evaluation(fitness=float(candidate["np"]), completed=True, metrics={"m": 1.0})


def grid_like_factory() -> object:
    return grid_like_task


def engine_rate(repeats: int = 3) -> None:
    """The engine alone on the 40 cells of ``grid-rate`` as sleeping tasks (their durations
    grow with Np as real cells do): pool start, dispatch, the batch's tail and the shutdown,
    nearly independent of other load on the machine."""
    import os
    import statistics

    from cosim.tuning import EvaluationStore, LocalExecutor, StoredObjective, evaluate_grid

    space = HorizonSpace((10, 29), (1, 2))
    ideal = sum(0.1 + 0.01 * c["np"] for c in space.candidates())
    ratios = []
    for round_ in range(1, repeats + 1):
        walls = {}
        for workers in (1, 2):
            with tempfile.TemporaryDirectory() as tmp, EvaluationStore(Path(tmp) / "s") as store:
                t0 = time.perf_counter()
                with LocalExecutor(grid_like_factory, workers=workers) as executor:
                    objective = StoredObjective(
                        store, {"bench": "engine"}, executor, space.to_candidate,
                        cost=space.run_cost,
                    )  # fmt: skip
                    evaluate_grid(space.np_range, space.nc_range, objective)
                walls[workers] = time.perf_counter() - t0
        ratios.append(walls[1] / (2 * walls[2]))
        print(f"round {round_}: 1 worker {walls[1]:.2f} s (ideal {ideal:.2f}), 2 workers "
              f"{walls[2]:.2f} s (ideal {ideal / 2:.2f}); ratio {ratios[-1]:.3f} "
              f"(load average {os.getloadavg()[0]:.1f})", flush=True)  # fmt: skip
    print(f"engine: 2-worker rate / (2 x 1-worker rate), median of {repeats} = "
          f"{statistics.median(ratios):.3f}")  # fmt: skip


def optimum(store: str, grids: str) -> None:
    print(
        "| manoeuvre | km/h | ISSA Np, Nc | ISSA fitness | grid optimum Np, Nc | grid fitness "
        "| ISSA / optimum | distinct points ISSA simulated |"
    )
    print("|---|---:|---|---:|---|---:|---:|---:|")
    for maneuver in ("dlc", "lane_change"):
        for speed in (36, 54):
            best = json.loads((Path(grids) / f"grid_{maneuver}_{speed}kmh" / "best.json")
                              .read_text())  # fmt: skip
            study = horizons.study_from_options(
                base=None, maneuvers=[maneuver], speeds_kmh=[float(speed)]
            )
            with tempfile.TemporaryDirectory() as tmp:
                r = horizons.run_tune(study, SPACE, out_dir=tmp, store_path=store, workers=2,
                             show_progress=False)  # fmt: skip
            print(
                f"| {maneuver} | {speed} | {r.best_np}, {r.best_nc} | {r.best_fitness:.6f} | "
                f"{best['best_np']}, {best['best_nc']} | {best['best_fitness']:.6f} | "
                f"{r.best_fitness / best['best_fitness']:.4f} | {r.unique_evaluations} |"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("timing")
    p = sub.add_parser("grid-rate")
    p.add_argument("--repeats", type=int, default=3)
    p = sub.add_parser("engine-rate")
    p.add_argument("--repeats", type=int, default=3)
    p = sub.add_parser("optimum")
    p.add_argument("--store", required=True)
    p.add_argument("--grids", default="docs/results")
    args = parser.parse_args()
    if args.what == "timing":
        timing()
    elif args.what == "grid-rate":
        grid_rate(args.repeats)
    elif args.what == "engine-rate":
        engine_rate(args.repeats)
    else:
        optimum(args.store, args.grids)


if __name__ == "__main__":
    main()
