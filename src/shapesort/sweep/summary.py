"""A sweep's statistics: per setting, the solved share and the interquartile mean (IQM) of the
env steps to solve, with a 95% bootstrap confidence interval over seeds.

Reliable-RL practice (Agarwal et al., 2021, "Deep RL at the Edge of the Statistical Precipice")
reports the IQM with bootstrap intervals rather than a mean over a few seeds. Their package,
rliable 1.2, fails to import here with pandas 3 (its arch dependency), so this uses scipy: the
IQM is ``scipy.stats.trim_mean(x, 0.25)``, and the interval a percentile bootstrap over each
setting's own seeds (a setting is one stratum). A seed that did not solve counts at its
step budget, so an IQM over unsolved seeds is a lower bound, marked with ">".
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

BOOTSTRAP_RESAMPLES = 2_000


def iqm(values: np.ndarray) -> float:
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(values, dtype=np.float64), 0.25))


def iqm_interval(values: np.ndarray, seed: int = 0) -> tuple[float, float]:
    """A 95% percentile-bootstrap interval of the IQM over ``values`` (one per seed)."""
    values = np.asarray(values, dtype=np.float64)
    if len(values) < 2 or np.all(values == values[0]):
        return float(values[0]), float(values[0])
    from scipy.stats import bootstrap

    res = bootstrap((values,), iqm, n_resamples=BOOTSTRAP_RESAMPLES, method="percentile", random_state=seed)
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def settings_table(rows: list[dict[str, str]], params: list[str], budget: float) -> list[dict[str, Any]]:
    """One entry per setting: its values, solved k/n, and the IQM of steps to solve with its CI."""
    groups: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[p] for p in params), []).append(row)
    table = []
    for key, group in groups.items():
        steps = np.array(
            [
                float(r["env_steps_to_solve"]) if r["solved"] == "1" and r["env_steps_to_solve"] else budget
                for r in group
            ]
        )
        solved = sum(r["solved"] == "1" for r in group)
        low, high = iqm_interval(steps)
        table.append(
            {"setting": dict(zip(params, key)), "solved": solved, "runs": len(group), "iqm": iqm(steps),
             "low": low, "high": high, "bound": 2 * solved <= len(group)}
        )  # fmt: skip
    return table


def write_summary(out: Path, params: list[str], budget: float, command: str) -> tuple[Path, Path]:
    """``summary.md`` and ``sensitivity.png`` from ``out/results.csv``."""
    every = read_rows(out / "results.csv")
    rows = [r for r in every if r["status"] not in ("not run", "error")]
    failed = sum(r["status"] == "error" for r in every)
    table = settings_table(rows, params, budget)
    lines = [
        "# Sweep summary",
        "",
        f"`{command}`",
        "",
        "Per setting: the seeds that solved (greedy return at the target, within the step budget), and the",
        f"interquartile mean of the env steps to solve, an unsolved seed counting as the budget ({budget:,.0f}),",
        "with a 95% percentile-bootstrap interval over the seeds. '>' marks a lower bound (half or more unsolved).",
        *(["", f"{failed} trial(s) failed for good (status error in results.csv) and are left out."] if failed else []),
        "",
        "| " + " | ".join([*params, "solved", "IQM env steps to solve", "95% CI"]) + " |",
        "|" + "---|" * (len(params) + 3),
    ]
    for entry in table:
        mark = "> " if entry["bound"] else ""
        values = [entry["setting"][p] for p in params]
        lines.append(
            "| " + " | ".join([*values, f"{entry['solved']}/{entry['runs']}", f"{mark}{entry['iqm']:,.0f}",
                               f"[{entry['low']:,.0f}, {entry['high']:,.0f}]"]) + " |"
        )  # fmt: skip
    summary = out / "summary.md"
    summary.write_text("\n".join(lines) + "\n")
    return summary, _plot(out / "sensitivity.png", table, params)


def _plot(path: Path, table: list[dict[str, Any]], params: list[str]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = params or ["setting"]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.8), squeeze=False)
    for ax, param in zip(axes[0], panels):
        for entry in table:
            x = entry["setting"].get(param, "default")
            ax.errorbar(
                [str(x)], [entry["iqm"]], yerr=[[entry["iqm"] - entry["low"]], [entry["high"] - entry["iqm"]]],
                fmt="o", capsize=4, alpha=0.8,
            )  # fmt: skip
        ax.set_xlabel(param)
        ax.set_ylabel("IQM env steps to solve (95% CI)")
        ax.grid(alpha=0.3)
    fig.suptitle("sensitivity: each point is one setting over its seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
