"""The seed paper's claim, measured: "training performance was sensitive to hyperparameters such as
the learning rate, batch size, and epsilon decay". Writes docs/sensitivity.md.

    python benchmarks/sensitivity.py [--seeds 0-4] [--default-cap 60000] [--paper-cap 20000]

For each preset and each of the three settings, one ``shapesort-sweep`` varies that setting alone
(the others at the preset's values) over the seeds, into ``runs/sensitivity/<preset>/<setting>``,
so a rerun reuses every finished trial. The paper preset never stops early, so it is capped in
env steps; a seed that does not solve counts at its cap.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "runs" / "sensitivity"
FACTORS = {"lr": "0.0005,0.001,0.002,0.004", "batch_size": "32,64,128", "eps_decay": "0.9,0.95,0.98"}


def sweep(preset: str, name: str, values: str, seeds: str, cap: int) -> Path:
    out = RUNS / preset / name
    command = [sys.executable, "-m", "shapesort", "sweep", "--out", str(out), "--seeds", seeds, "--preset", preset,
               "--param", f"{name}={values}", "--max-env-steps", str(cap)]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"sweep {preset}/{name} failed:\n{done.stderr[-2000:]}")
    return out


def section(preset: str, name: str, out: Path, cap: int) -> list[str]:
    sys.path.insert(0, str(ROOT / "src"))
    from shapesort.sweep.summary import iqm, iqm_interval, read_rows, settings_table

    rows = read_rows(out / "results.csv")
    table = settings_table(rows, [name], float(cap))
    lines = [
        f"| {name} | solved | IQM env steps to solve | 95% CI | IQM final greedy return | 95% CI |",
        "|---|---|---|---|---|---|",
    ]
    for entry in table:
        mark = "> " if entry["bound"] else ""
        finals = np.array([float(r["final_greedy_return"]) for r in rows if r[name] == entry["setting"][name]])
        low, high = iqm_interval(finals)
        lines.append(
            f"| {entry['setting'][name]} | {entry['solved']}/{entry['runs']} | {mark}{entry['iqm']:,.0f} "
            f"| [{entry['low']:,.0f}, {entry['high']:,.0f}] | {iqm(finals):.1f} | [{low:.1f}, {high:.1f}] |"
        )
    iqms = [e["iqm"] for e in table]
    spread = max(iqms) / min(iqms)
    solved = [e["solved"] for e in table]
    lines.append("")
    lines.append(
        f"Across these values the IQM of the env steps to solve spans {min(iqms):,.0f} to {max(iqms):,.0f} "
        f"({spread:.2f}x), and the seeds that solve span {min(solved)} to {max(solved)} of {table[0]['runs']}."
    )
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0-4")
    p.add_argument("--default-cap", type=int, default=60_000)
    p.add_argument("--paper-cap", type=int, default=20_000)
    args = p.parse_args()
    caps = {"default": args.default_cap, "paper": args.paper_cap}
    doc = [
        "# Sensitivity to the learning rate, the batch size and the epsilon decay",
        "",
        "Regenerate it with: `python benchmarks/sensitivity.py "
        f"--seeds {args.seeds} --default-cap {args.default_cap} --paper-cap {args.paper_cap}`",
        "",
        'The seed paper reports that training "was sensitive to hyperparameters such as the learning rate,',
        'batch size, and epsilon decay", with no study. Here each setting is varied alone, with the',
        "others at the preset's values, over the same seeds; each point is one `shapesort-sweep` setting.",
        "A run solves when it stops at the preset's target: a greedy return of 150 and, for the",
        "default, paths within 1.05x the shortest; its env steps to solve are those at which the",
        "greedy return first reached 150. The paper preset has no early stop, so it never solves by",
        "that rule, and its table shows that no value of these three settings turns it into a learner",
        "within the cap; its final greedy return (the exact expected return of the greedy policy at the",
        "cap) is what separates its settings. The IQM of the steps counts an unsolved seed at its cap;",
        "'>' marks a lower bound. Each interval is a 95% percentile bootstrap over the seeds.",
    ]
    for preset in ("default", "paper"):
        doc += ["", f"## `--preset {preset}`, capped at {caps[preset]:,} env steps"]
        for name, values in FACTORS.items():
            out = sweep(preset, name, values, args.seeds, caps[preset])
            doc += ["", f"### {name}", "", *section(preset, name, out, caps[preset])]
            print(f"{preset} {name}: done", flush=True)
    (ROOT / "docs" / "sensitivity.md").write_text("\n".join(doc) + "\n")
    print("wrote docs/sensitivity.md")


if __name__ == "__main__":
    main()
