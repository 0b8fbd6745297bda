"""Run a sweep's remaining trials on Ray Tune: locally, or on the cluster at an address.

Imported only by ``shapesort-sweep`` (it needs the ``[sweep]`` extra). Each trial is a Tune
function trainable that calls :func:`shapesort.sweep.plan.run_trial`, which reports the greedy
return after every round, so that ASHA can stop the weakest trials early.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import Any

from shapesort.errors import SweepError
from shapesort.sweep.plan import SweepPlan, Trial, run_trial

#: Ray's shared-memory object store, kept small: trials exchange only a few numbers.
OBJECT_STORE_BYTES = 80 * 1024**2
#: Times Tune restarts a trial whose worker died or that raised. A restarted trial resumes from
#: its folder's checkpoint (train() always does), so a lost worker costs only the rounds since.
TRIAL_RETRIES = 2


def _trainable(params: dict[str, Any]) -> None:
    from ray import tune

    run_trial(params["plan"], params["trial"], report=tune.report)


def run_trials(
    plan: SweepPlan, trials: list[Trial], *, address: str, cpus_per_trial: float, scheduler: str, done: int
) -> dict[Trial, dict[str, Any]]:
    """Run ``trials`` on Ray; returns each one's last reported row (with its status)."""
    try:
        import ray
        from ray import tune
        from ray.tune.schedulers import ASHAScheduler
    except ImportError:
        raise SweepError('shapesort-sweep needs Ray Tune: pip install -e ".[sweep]"') from None
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": logging.ERROR, "log_to_driver": True}
    if address == "local":
        kwargs.update(num_cpus=os.cpu_count(), object_store_memory=OBJECT_STORE_BYTES)
    try:
        ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise SweepError(f"--address {address}: cannot join Ray ({str(err).splitlines()[0][:160]})") from None
    try:
        plan_data = {"out": str(plan.out), "base": plan.base, "params": plan.params, "seeds": plan.seeds}
        space = {
            "plan": plan_data,
            "trial": tune.grid_search(
                [{"setting": [list(p) for p in t.setting], "seed": t.seed, "folder": str(t.folder)} for t in trials]
            ),
        }
        # ASHA compares trials at equal env steps: a rung every 3x, the first at a tenth of the budget
        budget = int(plan.base.get("max_env_steps") or 1_000_000)
        asha = (
            ASHAScheduler(time_attr="env_steps", max_t=budget, grace_period=max(1, budget // 10), reduction_factor=3)
            if scheduler == "asha"
            else None
        )
        tuner = tune.Tuner(
            tune.with_resources(_trainable, {"cpu": cpus_per_trial}),
            param_space=space,
            tune_config=tune.TuneConfig(
                metric="greedy_return", mode="max", scheduler=asha, max_concurrent_trials=None, reuse_actors=False
            ),
            run_config=tune.RunConfig(
                name="tune",
                storage_path=str(plan.out / "ray"),
                verbose=0,
                callbacks=[_progress(len(trials) + done, done)],
                failure_config=tune.FailureConfig(max_failures=TRIAL_RETRIES),
            ),
        )
        grid = tuner.fit()
        rows: dict[Trial, dict[str, Any]] = {}
        by_folder = {str(t.folder): t for t in trials}
        for i in range(len(grid)):
            result = grid[i]
            trial = by_folder[(result.config or {})["trial"]["folder"]]
            metrics = result.metrics or {}
            status = "error" if result.error else ("finished" if (trial.folder / "result.json").exists() else "stopped")
            rows[trial] = {
                "status": status,
                "final_greedy_return": metrics.get("greedy_return"),
                "env_steps": metrics.get("env_steps"),
                "solved": 0,
            }
        return rows
    finally:
        ray.shutdown()


def _progress(total: int, reused: int) -> Any:
    """A Tune callback that prints one line for the whole sweep, on stderr: done, running, left."""
    from ray.tune import Callback

    class Progress(Callback):
        def __init__(self) -> None:
            self.done = self.running = 0

        def _show(self) -> None:
            left = total - reused - self.done - self.running
            print(
                f"sweep: {self.done + reused} done ({reused} reused), {self.running} running, {left} left",
                file=sys.stderr,
                flush=True,
            )

        def on_trial_start(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self.running += 1
            self._show()

        def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self.running, self.done = self.running - 1, self.done + 1
            self._show()

        def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self.on_trial_complete(iteration, trials, trial)

        def on_trial_recover(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self.running -= 1  # failed, to be started again (and counted again when it starts)

    return Progress()
