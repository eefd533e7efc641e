"""Local process engine: task exceptions, dying workers, blame, task built once per worker."""

import functools

import pytest
from tuning_doubles import markers, toy_factory, toy_fitness

from cosim.tuning import Evaluation, LocalExecutor, Penalty, TuningError, TuningInputError


def run_all(executor, candidates):
    results = {}
    for candidate, evaluation in executor.map_unordered(candidates):
        key = (candidate["np"], candidate["nc"])
        assert key not in results, f"{key} yielded twice"
        results[key] = evaluation
    return results


def cand(*pairs):
    return [{"np": a, "nc": b} for a, b in pairs]


def test_exceptions_become_failed_evaluations(tmp_path):
    factory = toy_factory(
        marker_dir=tmp_path,
        raise_for=[(7, 2)],
        unpicklable_for=[(8, 2)],
        diverge_for=[(9, 3)],
    )
    candidates = cand((4, 1), (7, 2), (8, 2), (9, 3), (17, 4), (10, 4))
    with LocalExecutor(factory, workers=2, penalty=Penalty(1e6)) as executor:
        results = run_all(executor, candidates)
        assert executor.worker_deaths == 0
    assert set(results) == {(c["np"], c["nc"]) for c in candidates}
    raised = results[(7, 2)]
    assert not raised.completed and raised.fitness == 2e6
    assert raised.reason == "ValueError: toy failure at Np=7, Nc=2"
    # An exception that cannot cross a process boundary is converted inside the worker.
    stubborn = results[(8, 2)]
    assert stubborn.reason == "StubbornError: native error 7: solver blew up at Np=8"
    assert stubborn.fitness == 2e6
    diverged = results[(9, 3)]
    assert diverged.reason == "diverged at t=5.0 s (Np=9)" and diverged.fitness == 1.5e6
    for key in [(4, 1), (17, 4), (10, 4)]:
        assert results[key].completed and results[key].fitness == toy_fitness(*key)
        assert results[key].metrics["lateral_error_max"] == pytest.approx(0.01 * key[0])
    # The task is built once per worker process: two workers, no deaths, two builds.
    assert markers(tmp_path, "build") == ["build", "build"]
    assert len(markers(tmp_path, "sim")) == len(candidates)


@pytest.mark.slow
def test_dying_workers_blame_only_the_culprit(tmp_path):
    """Culprits are retried once, then recorded; innocent companions in flight complete."""
    factory = toy_factory(sleep=0.5, marker_dir=tmp_path, segfault_for=[(5, 3)], exit_for=[(6, 1)])
    with LocalExecutor(factory, workers=2) as executor:
        # Warm both workers up, so the next two candidates start at the same moment.
        warm = run_all(executor, cand((2, 1), (2, 2)))
        assert all(ev.completed for ev in warm.values())
        pair = run_all(executor, cand((5, 3), (6, 2)))
        assert executor.worker_deaths == 2
        more = run_all(executor, cand((12, 4), (6, 1), (9, 2), (10, 3)))
        deaths = executor.worker_deaths
    segv, exited = pair[(5, 3)], more[(6, 1)]
    assert not segv.completed and segv.reason == "worker process died twice (killed by SIGSEGV)"
    assert segv.fitness == Penalty()()
    assert not exited.completed and exited.reason == "worker process died twice (exit code 1)"
    sims = markers(tmp_path, "sim")
    assert sims.count("sim_5_3") == 2 and sims.count("sim_6_1") == 2  # one retry each
    # (5, 3) died while (6, 2) was running (see toy_task): both were suspects, both were
    # retried alone, and only the culprit was blamed.
    assert pair[(6, 2)].completed and pair[(6, 2)].fitness == toy_fitness(6, 2)
    assert sims.count("sim_6_2") == 2
    for key in [(12, 4), (9, 2), (10, 3)]:
        assert more[key].completed, (key, more[key].reason)
        assert more[key].fitness == toy_fitness(*key)
        # Run once, or twice if it had started next to (6, 1) on a freshly spawned worker.
        assert sims.count(f"sim_{key[0]}_{key[1]}") in (1, 2)
    assert deaths == 4


@pytest.mark.slow
def test_culprit_alone_and_single_worker(tmp_path):
    factory = toy_factory(marker_dir=tmp_path, segfault_for=[(3, 3)], exit_for=[(4, 1)])
    with LocalExecutor(factory, workers=1) as executor:
        results = run_all(executor, cand((2, 1), (3, 3), (4, 2), (4, 1)))
        assert executor.worker_deaths == 4
        # The executor stays usable after deaths.
        again = run_all(executor, cand((5, 1)))
    assert results[(2, 1)].completed and results[(4, 2)].completed
    assert results[(3, 3)].reason == "worker process died twice (killed by SIGSEGV)"
    assert results[(4, 1)].reason == "worker process died twice (exit code 1)"
    assert again[(5, 1)].fitness == toy_fitness(5, 1)
    sims = markers(tmp_path, "sim")
    assert sims.count("sim_3_3") == 2 and sims.count("sim_4_1") == 2
    assert sims.count("sim_2_1") == sims.count("sim_4_2") == 1


def test_factory_errors_are_setup_errors_not_candidate_failures(tmp_path):
    with LocalExecutor(toy_factory(fail_build=True), workers=2) as executor:
        with pytest.raises(TuningError, match="building the evaluation task failed in a worker"):
            run_all(executor, cand((4, 1), (5, 1)))
    with LocalExecutor(toy_factory(crash_build=True), workers=1) as executor:
        with pytest.raises(TuningError, match="died twice before starting any evaluation"):
            run_all(executor, cand((4, 1)))


def test_in_process_mode(tmp_path):
    factory = toy_factory(marker_dir=tmp_path, raise_for=[(3, 1)])
    with LocalExecutor(factory, workers=1, in_process=True) as executor:
        results = run_all(executor, cand((3, 1), (17, 4)))
        results.update(run_all(executor, cand((16, 4))))
    assert results[(3, 1)].reason == "ValueError: toy failure at Np=3, Nc=1"
    assert results[(17, 4)].fitness == 0.0 and results[(16, 4)].completed
    assert markers(tmp_path, "build") == ["build"]
    with LocalExecutor(toy_factory(fail_build=True), in_process=True) as executor:
        with pytest.raises(TuningError, match="cannot load the plant"):
            run_all(executor, cand((3, 1)))


def _number_task_factory(value):
    return functools.partial(_constant, value)


def _constant(value, candidate):
    return value


@pytest.mark.parametrize(
    ("value", "completed", "reason"),
    [
        (0.25, True, None),
        (float("inf"), False, "the task returned a non-finite fitness inf"),
        ("0.3", False, "TypeError: the task returned a str, expected an Evaluation or a number"),
        (Evaluation(1.0, True, metrics={"bad": {1, 2}}), False, "TypeError: the task returned bad"),
        (Evaluation(7.0, False), False, "the task reported a failed run without a reason"),
    ],
)
def test_task_results_are_checked(value, completed, reason):
    factory = functools.partial(_number_task_factory, value)
    with LocalExecutor(factory, in_process=True) as executor:
        [(_, evaluation)] = list(executor.map_unordered(cand((3, 1))))
    assert evaluation.completed is completed
    if reason is None:
        assert evaluation.fitness == value and evaluation.reason is None
    else:
        assert evaluation.reason.startswith(reason) and evaluation.fitness == Penalty()()


def test_bad_executor_arguments():
    with pytest.raises(TuningInputError, match="workers must be an integer >= 1, got 0"):
        LocalExecutor(toy_factory(), workers=0)
    with pytest.raises(TuningInputError, match="workers must be an integer >= 1, got 2.5"):
        LocalExecutor(toy_factory(), workers=2.5)
    with pytest.raises(TuningInputError, match="in_process=True needs workers=1"):
        LocalExecutor(toy_factory(), workers=2, in_process=True)
    with pytest.raises(TuningInputError, match="must be picklable"):
        LocalExecutor(lambda: lambda c: 0.0, workers=2)
    with pytest.raises(TuningInputError, match="zero-argument callable"):
        LocalExecutor("not callable", workers=2)
