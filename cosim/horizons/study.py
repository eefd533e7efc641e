"""``cosim tune``, ``cosim grid`` and ``cosim compare``: horizon tuning over co-simulation.

All three share one evaluation store (SQLite, default ``cosim_evaluations.sqlite`` in the
working directory, ``--store`` to change it). An evaluation is keyed by the plant FMU's and the
mapping's SHA-256, the scenario settings (manoeuvre, speed, controller settings other than the
horizons, plant parameters), the fitness weights, the way scenarios combine, and (Np, Nc);
whatever one command simulated, the others reuse.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from cosim.closedloop import Scenario, build_scenario, run_closed_loop
from cosim.closedloop.plots import plot_runs
from cosim.errors import ScenarioError
from cosim.horizon_task import (
    FitnessWeights,
    fitness_bound,
    horizon_task_factory,
    scenario_label,
)
from cosim.output_dir import create_output_dir
from cosim.perturbations import PerturbationSet
from cosim.plant import open_plant
from cosim.plant.mapping import DEFAULT_MAPPING
from cosim.tuning import (
    EvaluationStore,
    HorizonSpace,
    Penalty,
    StoredObjective,
    file_sha256,
    make_executor,
)
from cosim.tuning.evaluation import COMBINE_MODES
from cosim.tuning.margin import StabilityMargin, probe_margin
from cosim.tuning.objective import ScenarioStoredObjective

DEFAULT_STORE = "cosim_evaluations.sqlite"
CONTEXT_VERSION = 1


@dataclass(frozen=True)
class HorizonStudy:
    """Scenarios scored together, how they combine, and where evaluations are kept."""

    scenarios: tuple[Scenario, ...]
    weights: FitnessWeights = FitnessWeights()
    mode: str = "sum"
    penalty: Penalty | None = None  # None: the bounded penalty of horizon_task.fitness_bound
    k: float = 1.0  # the k of mode "mean+std"

    def __post_init__(self) -> None:
        if self.mode not in COMBINE_MODES:
            raise ScenarioError(
                f"--combine must be one of {', '.join(COMBINE_MODES)}, got {self.mode!r}"
            )
        if (
            isinstance(self.k, bool)
            or not isinstance(self.k, int | float)
            or not (math.isfinite(self.k) and self.k >= 0)
        ):
            raise ScenarioError(f"k of mean+std (--k) must be a finite number >= 0, got {self.k!r}")
        if not self.scenarios:
            raise ScenarioError("at least one scenario is needed")
        labels = [scenario_label(s) for s in self.scenarios]
        if len(set(labels)) != len(labels):
            raise ScenarioError(f"scenarios must differ in manoeuvre or speed, got {labels}")
        if self.penalty is None:
            bound = fitness_bound(list(self.scenarios), self.weights, self.mode, self.k)
            object.__setattr__(self, "penalty", Penalty(bound))

    def fitness_definition(self) -> str:
        text = (
            f"{self.weights.lateral:g} * mean|lateral error| (m) + "
            f"{self.weights.yaw:g} * mean|yaw error| (rad)"
        )
        how = self.mode + (f" (k = {self.k:g})" if self.mode == "mean+std" else "")
        return text + (f", combined by {how}" if len(self.scenarios) > 1 else "")

    @property
    def label(self) -> str:
        return " + ".join(scenario_label(s) for s in self.scenarios)

    def context(self) -> dict[str, Any]:
        """Everything but (Np, Nc) that determines an evaluation's result.

        The controller settings are the resolved :class:`controller.MPCConfig` (defaults
        included), the plant and mapping are their files' SHA-256, and ``code`` hashes the
        sources of the plant master, the closed loop and the controller, so that a change of
        a default or of the code never reuses evaluations made before it."""
        scenarios = []
        for s in self.scenarios:
            data = s.to_dict()
            data.pop("horizons", None)  # evaluations run fixed horizons (with_horizons)
            data["plant"] = file_sha256(s.plant)
            data["mapping"] = file_sha256(s.mapping or DEFAULT_MAPPING)
            data["controller"] = {
                k: v for k, v in s.mpc_config().to_dict().items() if k not in ("np", "nc")
            }
            scenarios.append(data)
        context = {
            "version": CONTEXT_VERSION,
            "code": source_hash(),
            "scenarios": scenarios,
            "fitness": {"lateral": self.weights.lateral, "yaw": self.weights.yaw},
        }
        if len(scenarios) > 1:
            context["combine"] = self.mode
            if self.mode == "mean+std":
                context["k"] = self.k
        return context


def source_hash() -> str:
    """SHA-256 over the sources whose behaviour decides a closed-loop result."""
    root = Path(__file__).resolve().parent.parent
    files = sorted(
        [*(root / "controller").glob("*.py"), *(root / "cosim" / "plant").glob("*.py"),
         *(root / "cosim" / "closedloop").glob("*.py"), root / "cosim" / "horizon_task.py"]
    )  # fmt: skip
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def study_from_options(
    *,
    base: dict[str, Any] | None,
    maneuvers: Sequence[str],
    speeds: Sequence[float],
    mode: str = "sum",
    w_lat: float = 1.0,
    w_yaw: float = 1.0,
    perturbations: PerturbationSet | None = None,
    k: float = 1.0,
    **overrides: Any,
) -> HorizonStudy:
    """One scenario per (manoeuvre, speed) pair, all sharing ``base`` and ``overrides``;
    with ``perturbations``, each of them under every perturbation of the set."""
    scenarios = tuple(
        build_scenario(base, maneuver=m, speed=v, **overrides)
        for m, v in itertools.product(maneuvers, speeds)
    )
    if perturbations is not None:
        scenarios = perturbed_scenarios(scenarios, perturbations)
    for s in scenarios:
        check_scenario(s)
    return HorizonStudy(scenarios, FitnessWeights(w_lat, w_yaw), mode, k=k)


def perturbed_scenarios(
    scenarios: Sequence[Scenario], perturbations: PerturbationSet
) -> tuple[Scenario, ...]:
    """Each scenario under every perturbation of the set (robust tuning).

    Scales act on the scenario's plant parameters, else on the FMU's start values; a key
    whose plant parameter the FMU lacks is a :class:`ScenarioError` here, before any worker
    starts, and so are two perturbations that give the same scenario (a ``speed`` replaces
    every scenario's speed, so a set with one serves one speed)."""
    out: dict[str, Scenario] = {}
    origin: dict[str, str] = {}
    defaults: dict[tuple, dict[str, float]] = {}
    for base in scenarios:
        key = (base.plant, base.mapping, base.interface)
        if key not in defaults:
            plant = open_plant(base.plant, base.mapping, interface=base.interface)
            try:
                defaults[key] = plant.parameter_defaults()
            finally:
                plant.close()
        for perturbation, scenario in perturbations.scenarios(base, defaults[key]):
            label = scenario_label(scenario)
            here = f"{perturbation.name!r} of {scenario_label(base)}"
            if label in out:
                raise ScenarioError(
                    f"{perturbations.source}: perturbations {origin[label]} and {here} give "
                    f"the same scenario {label}; expected distinct ones (a perturbation's "
                    "speed replaces every scenario's speed: tune one speed at a time)"
                )
            out[label], origin[label] = scenario, here
    return tuple(out.values())


def check_scenario(scenario: Scenario) -> None:
    """Fail fast, in the main process, on a setup error that every evaluation would hit."""
    from controller import make_maneuver

    try:
        make_maneuver(scenario.maneuver, **scenario.maneuver_params)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"maneuver {scenario.maneuver}: {exc}") from None
    plant = open_plant(scenario.plant, scenario.mapping, interface=scenario.interface)
    try:
        plant.start(scenario.speed_mps, scenario.plant_parameters)
    finally:
        plant.close()


@contextlib.contextmanager
def open_objective(
    study: HorizonStudy,
    space: HorizonSpace,
    *,
    store_path: str | Path,
    workers: int,
    scheduler: str | None,
    progress: Any = None,
) -> Iterator[StoredObjective]:
    """A :class:`StoredObjective` over the study's scenarios, store and executor."""
    factory = horizon_task_factory(
        list(study.scenarios), study.weights, study.mode, study.penalty, study.k
    )
    context = study.context()
    with (
        EvaluationStore(store_path) as store,
        make_executor(
            factory, workers=workers, scheduler=scheduler, penalty=study.penalty
        ) as executor,
    ):
        if len(study.scenarios) == 1:
            yield StoredObjective(
                store, context, executor, space.to_candidate, study.penalty, progress=progress
            )
            return
        scenario_contexts = {
            scenario_label(s): HorizonStudy((s,), study.weights).context() for s in study.scenarios
        }  # what a study of each scenario alone stores, so the studies share evaluations
        yield ScenarioStoredObjective(
            store, context, scenario_contexts, executor, space.to_candidate, study.mode,
            study.penalty, progress=progress, k=study.k,
        )  # fmt: skip


def run_tune(
    study: HorizonStudy,
    space: HorizonSpace,
    *,
    out_dir: str | Path,
    optimizer: str = "issa",
    pop_size: int = 30,
    max_iter: int = 50,
    seed: int | None = 0,
    store_path: str | Path = DEFAULT_STORE,
    workers: int = 2,
    scheduler: str | None = None,
    show_progress: bool = True,
    margin: bool = True,
) -> Any:
    """Tune (Np, Nc) for the study; writes result.json, convergence.png, horizons.png.

    With ``margin``, the tuned pair's stability margin (:mod:`cosim.tuning.margin`) is
    probed afterwards (when the tuned pair completed) and stored in ``result.json`` and
    ``result.stability_margin``."""
    from cosim.tuning.tune import tune

    with open_objective(
        study, space, store_path=store_path, workers=workers, scheduler=scheduler
    ) as objective:
        result = tune(
            objective, space, optimizer=optimizer, pop_size=pop_size, max_iter=max_iter,
            seed=seed, out_dir=out_dir, show_progress=show_progress,
            extra={"scenarios": study.label, "fitness_definition": study.fitness_definition()},
        )  # fmt: skip
        if margin and result.best_completed:
            result.stability_margin = tuned_margin(objective, result, space, out_dir)
    return result


def tuned_margin(
    objective: StoredObjective, result: Any, space: HorizonSpace, out_dir: str | Path
) -> StabilityMargin:
    """The stability margin of the tuned pair, probed through the study's objective (a cell
    fails when any of the study's scenarios fails), added to ``result.json``."""
    before = objective.n_simulated
    found = probe_margin(
        lambda cells: [not e.completed for e in objective.evaluate(cells)],
        result.best_np, result.best_nc, space.np_range,
    )  # fmt: skip
    path = Path(out_dir) / "result.json"
    data = json.loads(path.read_text())
    data["stability_margin"] = {**found.to_dict(), "simulations": objective.n_simulated - before}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(path)
    return found


def run_grid(
    study: HorizonStudy,
    space: HorizonSpace,
    *,
    out_dir: str | Path,
    store_path: str | Path = DEFAULT_STORE,
    workers: int = 2,
    scheduler: str | None = None,
    show_progress: bool = True,
) -> pd.DataFrame:
    """Evaluate the whole domain; writes grid.csv, heatmap.png and best.json."""
    from tqdm import tqdm

    from cosim.tuning import best_of_grid, evaluate_grid, plot_grid_heatmap

    bar = tqdm(total=len(space.candidates()), desc="grid", disable=not show_progress)

    def progress(done: int, total: int, best: float) -> None:
        bar.total = total
        bar.n = done
        bar.set_postfix(best=f"{best:.5g}" if math.isfinite(best) else "-")
        bar.refresh()

    try:
        with open_objective(
            study, space, store_path=store_path, workers=workers, scheduler=scheduler,
            progress=progress,
        ) as objective:  # fmt: skip
            df = evaluate_grid(space.np_range, space.nc_range, objective)
            counts = {"simulations": objective.n_simulated, "store_hits": objective.n_store_hits}
    finally:
        bar.close()
    out = create_output_dir(out_dir)
    flat = df.drop(columns=["metrics"]).join(pd.json_normalize(df["metrics"].tolist()))
    flat.to_csv(out / "grid.csv", index=False)
    title = f"fitness over (Np, Nc): {study.label}\n{study.fitness_definition()}"
    plot_grid_heatmap(df, out / "heatmap.png", title=title, fitness_label="fitness (m + rad)")
    best = best_of_grid(df)
    (out / "best.json").write_text(
        json.dumps(
            {"best_np": int(best.np), "best_nc": int(best.nc),
             "best_fitness": float(best.fitness), "completed": bool(best.completed),
             "cells": len(df), "failed_cells": int((~df.completed).sum()),
             "scenarios": study.label},
            indent=2,
        )
        + "\n"
    )  # fmt: skip
    df.attrs.update(counts)  # simulated candidates and store hits, for the command's summary
    return df


# --- the paper's comparison (Tables 3 and 4, Figs. 9 and 11) -----------------------------

PAPER_HORIZONS = {"dlc": (12, 3), "lane_change": (12, 5)}
NN_MPC_HORIZONS = (35, 5)
PAPER_MAX_LATERAL_ERROR = {  # Tables 3 and 4, metres
    ("dlc", 36.0): {"MPC": 0.5815, "NN-MPC": 0.8431, "ISSA+MPC": 0.2702},
    ("dlc", 54.0): {"MPC": 0.9101, "NN-MPC": 1.4579, "ISSA+MPC": 0.3145},
    ("lane_change", 36.0): {"MPC": 0.5867, "NN-MPC": 0.4814, "ISSA+MPC": 0.1110},
    ("lane_change", 54.0): {"MPC": 0.9797, "NN-MPC": 0.4690, "ISSA+MPC": 0.1297},
}


def run_compare(
    base: dict[str, Any] | None,
    *,
    out_dir: str | Path,
    speeds: Sequence[float] = (36.0, 54.0),
    space: HorizonSpace,
    optimizer: str = "issa",
    pop_size: int = 30,
    max_iter: int = 50,
    seed: int | None = 0,
    store_path: str | Path = DEFAULT_STORE,
    workers: int = 2,
    scheduler: str | None = None,
    show_progress: bool = True,
    **overrides: Any,
) -> pd.DataFrame:
    """MPC with the paper's horizons, the NN-MPC horizons, and ISSA-tuned horizons."""
    out = Path(out_dir)
    rows = []
    for maneuver, speed in itertools.product(PAPER_HORIZONS, speeds):
        study = study_from_options(base=base, maneuvers=[maneuver], speeds=[speed], **overrides)
        scenario = study.scenarios[0]
        create_output_dir(out)
        print(f"tuning Np, Nc for {study.label} with {optimizer} (stored points are free)")
        tuned = run_tune(
            study, space, out_dir=out / f"tune_{maneuver}_{speed:g}kmh", optimizer=optimizer,
            pop_size=pop_size, max_iter=max_iter, seed=seed, store_path=store_path,
            workers=workers, scheduler=scheduler, show_progress=show_progress,
        )  # fmt: skip
        tuned_name = f"{optimizer.upper()}+MPC"
        controllers = {
            "MPC": PAPER_HORIZONS[maneuver],
            "NN-MPC": NN_MPC_HORIZONS,
            tuned_name: (tuned.best_np, tuned.best_nc),
        }
        runs = []
        paper = PAPER_MAX_LATERAL_ERROR.get((maneuver, float(speed)), {})
        for name, (np_, nc) in controllers.items():
            result = run_closed_loop(scenario.with_horizons(np_, nc))
            s = result.summary
            rows.append({
                "maneuver": maneuver, "speed_kmh": speed, "controller": name,
                "np": np_, "nc": nc, "completed": s["completed"],
                "max_abs_lateral_error_m": s["max_abs_lateral_error_m"],
                "rms_lateral_error_m": s["rms_lateral_error_m"],
                "max_abs_lateral_accel_mps2": s["max_abs_lateral_accel_mps2"],
                "max_abs_steering_rad": s["max_abs_steering_rad"],
                "fitness": study.weights.fitness(s) if s["completed"] else None,
                "paper_max_abs_lateral_error_m": paper.get(name),
            })  # fmt: skip
            runs.append((f"{name} (Np={np_}, Nc={nc})", result))
        plot_runs(runs, out / f"{maneuver}_{speed:g}kmh", title=f"{maneuver} at {speed:g} km/h")
    df = pd.DataFrame(rows)
    df["reduction_vs_mpc_pct"] = _reduction(df, "max_abs_lateral_error_m", df["completed"])
    df["paper_reduction_vs_mpc_pct"] = _reduction(df, "paper_max_abs_lateral_error_m")
    df.to_csv(out / "comparison.csv", index=False)
    (out / "comparison.md").write_text(comparison_markdown(df))
    return df


def _reduction(df: pd.DataFrame, column: str, completed: pd.Series | None = None) -> pd.Series:
    """100 * (MPC - this) / MPC for each manoeuvre and speed; undefined (None) where the MPC
    run or this run did not complete (an error at the divergence stop means nothing)."""
    mpc = df[df.controller == "MPC"].set_index(["maneuver", "speed_kmh"])[column]
    if completed is not None:
        ok = completed.astype(bool)
        mpc_ok = ok[df.controller == "MPC"].set_axis(mpc.index)
        mpc = mpc.where(mpc_ok)
        df = df.assign(**{column: df[column].where(ok)})
    reference = [mpc.get((m, v)) for m, v in zip(df.maneuver, df.speed_kmh, strict=True)]
    return pd.Series(
        [
            None if r is None or x is None or pd.isna(r) or pd.isna(x) else 100 * (r - x) / r
            for r, x in zip(reference, df[column], strict=True)
        ],
        index=df.index,
    )


def comparison_markdown(df: pd.DataFrame) -> str:
    """Tables 3 and 4 in the paper's layout, ours beside the paper's numbers."""
    titles = {"dlc": "Table 3: double lane change", "lane_change": "Table 4: lane change"}
    lines = ["# Maximum absolute lateral error (m), ours vs the paper", ""]
    for maneuver, group in df.groupby("maneuver", sort=False):
        speeds = sorted(group.speed_kmh.unique())
        lines.append(f"## {titles.get(maneuver, maneuver)}")
        lines.append("")
        if len(speeds) > 1:
            lines.append(f"Np, Nc per speed ({' / '.join(f'{v:g}' for v in speeds)} km/h) "
                         "where they differ.")  # fmt: skip
            lines.append("")
        header = (
            "| controller | Np, Nc | "
            + " | ".join(f"{v:g} km/h ours | {v:g} km/h paper" for v in speeds)
            + " |"
        )
        lines += [header, "|---|---|" + "---:|---:|" * len(speeds)]
        for name, rows in group.groupby("controller", sort=False):
            cells = []
            for v in speeds:
                row = rows[rows.speed_kmh == v].iloc[0]
                ours = _fmt(row.max_abs_lateral_error_m, row.reduction_vs_mpc_pct,
                            completed=bool(row.completed))  # fmt: skip
                paper = _fmt(row.paper_max_abs_lateral_error_m, row.paper_reduction_vs_mpc_pct)
                cells += [ours, paper]
            pairs = [
                f"{int(r.np)}, {int(r.nc)}" for r in rows.sort_values("speed_kmh").itertuples()
            ]
            horizons = " / ".join(dict.fromkeys(pairs))
            lines.append(f"| {name} | {horizons} | " + " | ".join(cells) + " |")
        lines.append("")
    lines.append(
        "Changes in brackets are relative to MPC with the paper's fixed horizons. The paper's "
        "ISSA+MPC horizons were Np = 16, Nc = 3 (double lane change) and Np = 13, Nc = 13 "
        "(lane change); ours are tuned on this plant for each manoeuvre and speed. NN-MPC is "
        "the paper's neural-network result (Np = 35, Nc = 5) run with our MPC."
    )
    return "\n".join(lines) + "\n"


def _fmt(value: Any, reduction: Any, completed: bool = True) -> str:
    if value is None or pd.isna(value):
        return "-"
    text = f"{value:.4f}"
    if reduction is not None and not pd.isna(reduction) and abs(reduction) > 1e-9:
        text += f" ({-reduction:+.1f} %)"
    return text if completed else text + " (not completed)"


# --- horizons scheduled by speed (docs/schedule.md) --------------------------------------


def run_schedule_tune(
    base: dict[str, Any] | None,
    *,
    maneuvers: Sequence[str],
    speeds: Sequence[float],
    schedule_path: str | Path,
    out_dir: str | Path,
    space: HorizonSpace,
    w_lat: float = 1.0,
    w_yaw: float = 1.0,
    **tune_options: Any,
) -> tuple[Any, list[Any]]:
    """Tune (Np, Nc) at each speed on its own (one study per speed, sharing the store) and
    write the schedule: bands midway between the tuned speeds, the outer ones open-ended.

    ``tune_options`` go to :func:`run_tune` (optimizer, pop_size, ...) except the scenario
    overrides (plant, T, ...), which go to each study. Returns the schedule and the results."""
    from controller.schedule import HorizonSchedule
    from cosim.schedule import write_schedule

    run_keys = {"optimizer", "pop_size", "max_iter", "seed", "store_path", "workers",
                "scheduler", "show_progress"}  # fmt: skip
    options = {k: v for k, v in tune_options.items() if k in run_keys}
    overrides = {k: v for k, v in tune_options.items() if k not in run_keys}
    speeds = sorted(speeds)
    if len(set(speeds)) != len(speeds):
        raise ScenarioError(f"--speed values must differ for a schedule, got {list(speeds)}")
    out = create_output_dir(out_dir)
    results = []
    for speed in speeds:
        study = study_from_options(
            base=base, maneuvers=maneuvers, speeds=[speed], w_lat=w_lat, w_yaw=w_yaw, **overrides
        )
        print(f"tuning Np, Nc for {study.label} (stored points are free)")
        results.append(run_tune(study, space, out_dir=out / f"speed_{speed:g}kmh", **options))
    schedule = HorizonSchedule.from_tuned(list(speeds), [(r.best_np, r.best_nc) for r in results])
    header = (
        f"Horizons scheduled by speed: tuned on {' + '.join(maneuvers)} at "
        f"{', '.join(f'{v:g}' for v in speeds)} km/h\n(cosim tune --schedule); "
        "bands [speed_min, speed_max) in km/h"
    )
    write_schedule(schedule, schedule_path, header)
    return schedule, results
