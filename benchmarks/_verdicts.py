"""The verdict on each of the seed paper's claims, from claims.py's saved runs, by rules stated
here and in docs/claims.md: a claim holds, does not hold, or holds only when (the conditions).

Each rule compares arms over seeds. A difference counts only when its 95% bootstrap interval
(over seeds, paired by seed where both arms ran the same seeds) leaves out zero.
"""

from __future__ import annotations

import numpy as np

RESAMPLES = 2_000


def mean_interval(values: np.ndarray) -> tuple[float, float]:
    """A 95% percentile-bootstrap interval of the mean of ``values`` (one per seed)."""
    values = np.asarray(values, dtype=np.float64)
    if len(values) < 2:
        return float(values.mean()), float(values.mean())
    picks = np.random.default_rng(0).integers(0, len(values), size=(RESAMPLES, len(values)))
    means = values[picks].mean(axis=1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def _paired(rows: list[dict], arm: str, against: str, key) -> np.ndarray:  # noqa: ANN001  (key: row -> float)
    """Per seed that both arms ran: ``key(arm's run) - key(against's run)``."""
    mine = {r["seed"]: key(r) for r in rows if r["arm"] == arm}
    theirs = {r["seed"]: key(r) for r in rows if r["arm"] == against}
    return np.array([mine[s] - theirs[s] for s in sorted(set(mine) & set(theirs))], dtype=np.float64)


def drops_after_best(returns: list[float]) -> int:
    """How often the greedy return fell after it first reached its run's best."""
    if not returns:
        return 0
    first = returns.index(max(returns))
    return sum(1 for a, b in zip(returns[first:], returns[first + 1 :]) if b < a)


def median_drops(rows: list[dict], arm: str) -> float:
    """The median over ``arm``'s seeds of :func:`drops_after_best`."""
    return float(np.median([drops_after_best(r["greedy_return"]) for r in rows if r["arm"] == arm]))


def _signed(low: float, high: float) -> int:
    """+1 or -1 when the interval leaves out zero on that side, else 0."""
    return 1 if low > 0 else -1 if high < 0 else 0


def overestimation(rows: list[dict], setting: str) -> tuple[bool, bool, str]:
    """Claim (a) for one env and preset (``rows`` hold its two arms): does Double DQN lower the
    overestimation, and is it more stable? Returns both, and a sentence with the figures."""
    dqn, ddqn = f"{setting}, DQN", f"{setting}, Double DQN"
    bias = {arm: np.median([np.mean(r["q_bias"]) for r in rows if r["arm"] == arm]) for arm in (dqn, ddqn)}
    diff = _paired(rows, dqn, ddqn, lambda r: float(np.mean(r["q_bias"])))
    low, high = mean_interval(diff)
    drops = _paired(rows, ddqn, dqn, lambda r: drops_after_best(r["greedy_return"]))
    d_low, d_high = mean_interval(drops)
    fell = {arm: median_drops(rows, arm) for arm in (dqn, ddqn)}
    over = bias[dqn] > 0
    lowers = over and _signed(low, high) > 0
    stabler = _signed(d_low, d_high) < 0
    if not over:
        where = "further from" if abs(bias[ddqn]) > abs(bias[dqn]) else "nearer"
        value = (f"DQN does not overestimate: its mean q_bias is {bias[dqn]:+.2f} (a median over seeds), below V*; "
                 f"Double DQN's is {bias[ddqn]:+.2f}, {where} V* (DQN minus Double DQN, per seed: "
                 f"{diff.mean():+.2f} [{low:+.2f}, {high:+.2f}])")  # fmt: skip
    else:
        value = (f"DQN's mean q_bias is {bias[dqn]:+.2f}, Double DQN's {bias[ddqn]:+.2f} (DQN minus Double DQN, "
                 f"per seed: {diff.mean():+.2f} [{low:+.2f}, {high:+.2f}])")  # fmt: skip
    stable = (f"after first reaching its best, the greedy return fell {fell[ddqn]:.0f} times with Double DQN and "
              f"{fell[dqn]:.0f} with DQN (medians; Double DQN minus DQN, per seed: {drops.mean():+.1f} "
              f"[{d_low:+.1f}, {d_high:+.1f}])")  # fmt: skip
    return lowers, stabler, f"{value}; {stable}"


def verdict_line(holds: list[bool], settings: list[str]) -> str:
    """ "holds", "does not hold" or "holds only when ...", from whether it held in each setting."""
    if all(holds):
        return "**holds**"
    if not any(holds):
        return "**does not hold**"
    return "**holds only** " + ", ".join(s for s, h in zip(settings, holds) if h)


def claim_a(rows: list[dict]) -> list[str]:
    runs = [r for r in rows if r["claim"] == "a"]
    out, holds, settings = [], [], []
    for env in dict.fromkeys(r["env"] for r in runs):
        for setting in dict.fromkeys(r["arm"].split(",")[0] for r in runs if r["env"] == env):
            here = [r for r in runs if r["env"] == env and r["arm"].startswith(setting + ",")]
            if len({r["arm"] for r in here}) < 2:  # one arm has no finished run yet
                continue
            lowers, stabler, text = overestimation(here, setting)
            settings.append(f"on {env} with the {setting} values")
            holds.append(lowers and stabler)
            out.append(f"- {env}, {setting} values: {text}.")
    rule = ("(the rule: it holds where DQN overestimates, Double DQN's mean q_bias is lower, and its greedy "
            "return falls less often after first reaching the best, each difference outside its interval)")  # fmt: skip
    return [f"Verdict: {verdict_line(holds, settings)} {rule}.", "", *out]


def claim_b(rows: list[dict]) -> list[str]:
    runs = [r for r in rows if r["claim"] == "b"]
    solved = {arm: [r["solved_env_steps"] is not None for r in runs if r["arm"] == arm] for arm in dict.fromkeys(
        r["arm"] for r in runs)}  # fmt: skip
    if "default" not in solved:
        return []
    base = np.mean(solved["default"])
    out, parts = [], []
    for arm, part in (("no replay", "replay"), ("no target network", "the target network")):
        if arm not in solved:
            continue
        rate = float(np.mean(solved[arm]))
        essential = rate <= base / 2
        parts.append((part, essential))
        fell = {a: median_drops(runs, a) for a in (arm, "default")}
        out.append(f"- Without {part}: {sum(solved[arm])}/{len(solved[arm])} solved, against the default's "
                   f"{sum(solved['default'])}/{len(solved['default'])}: "
                   f"{'essential' if essential else 'not essential'}. After first reaching its best, its greedy "
                   f"return fell {fell[arm]:.0f} times (a median over seeds), the default's "
                   f"{fell['default']:.0f}.")  # fmt: skip
    holding = [p for p, e in parts if e]
    if len(holding) == len(parts):
        line = "**holds**"
    elif not holding:
        line = "**does not hold**"
    else:
        line = f"**holds only** for {' and '.join(holding)}"
    rule = "(the rule: a part is essential when at most half as many seeds solve without it)"
    return [f"Verdict: {line} {rule}.", "", *out]


def claim_d(rows: list[dict], decay_steps: dict[str, np.ndarray], below: dict[str, float]) -> list[str]:
    """``decay_steps``: per arm, each seed's env steps to the first best (the cap if never);
    ``below``: per arm, the share of runs that ended below the best."""
    if len(decay_steps) < 2:
        return []
    from scipy.stats import spearmanr

    rates = [float(arm.split()[-1]) for arm in decay_steps]
    x = [rate for rate, steps in zip(rates, decay_steps.values()) for _ in steps]
    rho = float(spearmanr(x, np.concatenate(list(decay_steps.values()))).statistic)
    fast = [below[a] for a, r in zip(decay_steps, rates) if r <= 0.9]
    slow = [below[a] for a, r in zip(decay_steps, rates) if r >= 0.98]
    faster, worse = rho > 0.3, np.mean(fast) > np.mean(slow)
    out = [f"- Speed: Spearman's rank correlation of the decay factor with the env steps to the first best, over "
           f"every run, is {rho:+.2f}: faster decay {'did' if faster else 'did not'} reach the best sooner "
           "(the rule: it did when the correlation is above +0.3).",
           f"- Settling below the best: {np.mean(fast):.0%} of the runs with a decay of x0.9 or faster ended below "
           f"the best at the cap, against {np.mean(slow):.0%} at x0.98 or slower."]  # fmt: skip
    if faster and worse:
        line = "**holds**"
    elif not (faster or worse):
        line = "**does not hold**"
    elif faster:
        line = "**holds only in part**: faster decay reached the best sooner, but did not settle below it more often"
    else:
        line = "**holds only in part**: fast decay settled below the best more often, but did not reach it sooner"
    return [f"Verdict: {line}.", "", *out]


def claim_e(ratio: float | None) -> list[str]:
    if ratio is None:
        return []
    slowed = ratio < 0.5
    return [f"Verdict: **{'holds' if slowed else 'does not hold'}**: with the window, training ran at {ratio:.3f}x "
            "the env steps per second (the rule: it holds below 0.5x)."]  # fmt: skip
