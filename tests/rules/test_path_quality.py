"""Shortest paths: computed from the rules, reported by the evaluator, and a stop criterion."""

import csv

import numpy as np
import pytest

import shapesort.training.run as run_mod
from shapesort.cli.eval import main as eval_main
from shapesort.evaluate import evaluate
from shapesort.rules.baselines import oracle_policy
from shapesort.rules.spec import (
    COLORS,
    MOVE_PX,
    OPTIMAL_STEPS_PER_TRIAL,
    SHAPES,
    START_X,
    WIDTH,
    bin_index,
    shortest_trial,
)  # fmt: skip
from shapesort.train import train
from shapesort.training.trial_table import TrialTable, greedy_trial_table


def test_the_shortest_trials_follow_from_the_rules():
    # from x = 400 (bin 2): a circle (bin 0) that is red (bin 0) needs 11 moves, a drop and a drop
    assert shortest_trial(0, 0) == 11 + 2
    # a square (bin 2, where it starts) that is yellow (bin 3): a drop, 10 moves, a drop
    assert shortest_trial(2, 3) == 10 + 2
    # the mean over the 16 objects is the 14.375 of the published shortest paths
    assert pytest.approx(14.375) == OPTIMAL_STEPS_PER_TRIAL
    # and no path through any other pair of drop positions is shorter
    positions = range(0, WIDTH + 1, MOVE_PX)
    for s in range(len(SHAPES)):
        for c in range(len(COLORS)):
            for x1 in (x for x in positions if bin_index(x) == s):
                for x2 in (x for x in positions if bin_index(x) == c):
                    assert shortest_trial(s, c) <= 2 + (abs(START_X - x1) + abs(x1 - x2)) // MOVE_PX


def test_the_oracle_takes_the_shortest_paths():
    table = greedy_trial_table(oracle_policy)
    assert table.steps_per_trial() == pytest.approx(OPTIMAL_STEPS_PER_TRIAL)
    metrics = evaluate(oracle_policy, episodes=30, seed=5)
    assert metrics.path_efficiency == 1.0
    assert metrics.mean_steps_per_trial == metrics.optimal_steps_per_trial
    # the optimum is that of the objects drawn: near the mean of 14.375, not equal to it
    assert abs(metrics.optimal_steps_per_trial - OPTIMAL_STEPS_PER_TRIAL) < 1.0


def test_a_wandering_policy_has_a_lower_path_efficiency_and_a_loop_has_no_finite_steps():
    def left_edge(obs):  # always to the left edge of the target bin, then drop: right, but longer
        stage = obs[:, 0] > 0.5
        target = np.where(stage, obs[:, 5:9].argmax(axis=1), obs[:, 1:5].argmax(axis=1))
        x, goal = np.rint(obs[:, 9] * WIDTH).astype(int), 200 * target
        return np.where(x == goal, 2, np.where(x < goal, 1, 0))

    metrics = evaluate(left_edge, episodes=30, seed=5)
    assert metrics.mean_return == 150 and metrics.path_efficiency < 0.9
    assert metrics.path_efficiency == pytest.approx(metrics.optimal_steps_per_trial / metrics.mean_steps_per_trial)
    looping = TrialTable(np.zeros((4, 4)), np.ones((4, 4), int), np.eye(4, dtype=bool))
    assert looping.steps_per_trial() == float("inf")


def test_eval_reports_path_quality_in_json_and_text(trained_run, capsys):
    import json

    assert eval_main(["--model", str(trained_run.folder / "model.pt"), "--episodes", "2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"optimal_steps_per_trial", "path_efficiency", "mean_steps_per_trial"} <= set(data)
    assert data["path_efficiency"] == pytest.approx(data["optimal_steps_per_trial"] / data["mean_steps_per_trial"])
    assert eval_main(["--model", str(trained_run.folder / "model.pt"), "--episodes", "2"]) == 0
    assert "shortest possible" in capsys.readouterr().out


def _table(steps: float) -> TrialTable:
    return TrialTable(np.full((4, 4), 30.0), np.full((4, 4), steps), np.zeros((4, 4), bool))


@pytest.mark.parametrize("steps, ratio, stops", [(20.0, 1.05, False), (15.0, 1.05, True), (20.0, None, True)])
def test_the_run_stops_only_once_the_paths_are_short_enough(steps, ratio, stops, tmp_path, tiny, monkeypatch):
    score = (_table(steps).expected_return(), _table(steps).steps_per_trial())
    monkeypatch.setattr(run_mod, "greedy_score", lambda *args, **kwargs: score)
    result = train(tiny(tmp_path, episodes=4, stop_at_return=150.0, stop_at_steps_ratio=ratio))
    assert result.solved_episode == 1  # the return target is met at once either way
    assert (result.stopped_by, result.episodes) == (("target", 1) if stops else ("episodes", 4))
    with open(tmp_path / "metrics.csv", newline="") as fh:
        assert {r["greedy_steps"] for r in csv.DictReader(fh)} == {str(steps)}
