"""Write ``docs/envs/<slug>.md`` for the newest version of every id, and ``docs/envs/index.md``, their table.

Each page is made from ``ShapeSortEnv``'s class docstring (its sections: description, starting
state, info, version history, and the notes on each variant) and from the registry itself: the
real spaces, the registered time limit, the best return, the id's fixed kwargs and every kwarg a
user may pass. The pages are committed; rerun this after changing the env or its docstring::

    python docs/_scripts/gen_env_pages.py           # rewrite the pages that changed
    python docs/_scripts/gen_env_pages.py --check   # exit 1, naming each page that is stale

The output depends on nothing but the code and ``docs/_static/envs/manifest.json`` (written by
``gen_gifs.py``, which says whose policy each GIF shows), so two runs write the same bytes.
"""

from __future__ import annotations

import argparse
import inspect
import sys
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

from common import ENV_PAGES, GIFS, entry_files, read_manifest, short_name, slug
from env_docstring import docstring_sections, variant_notes

import shapesort
from shapesort.drawing.pixels import MAX_FRAME, MIN_FRAME
from shapesort.env import OBS_TYPES, ShapeSortEnv
from shapesort.rules.spec import (
    ATTRIBUTE_VALUES,
    BOTH_CORRECT_BONUS,
    CORRECT_REWARD,
    DEFAULT_TRIALS,
    ENV_ID,
    LATEST_IDS,
    STEPS_PER_STAGE_LIMIT,
    SUPERSEDED,
    VARIANTS,
    WIDTH,
    WRONG_REWARD,
)
from shapesort.rules.task import MAX_QUEUE

HEADER = "<!-- Written by docs/_scripts/gen_env_pages.py from ShapeSortEnv's docstring and the registry. -->"

#: What each id changes from v0, in a line (the rest of each page is worked out from the code).
SUMMARIES: dict[str, str] = {
    "shapesort/ShapeSort-v0": "The seed paper's game: sort each object by shape, then by color, into 4 bins a stage.",
    "shapesort/ShapeSortSize-v1": "A third stage sorts by size (small, medium, large, huge).",
    "shapesort/ShapeSortTexture-v1": "A fourth stage sorts by texture (solid, striped, dotted, checkered).",
    "shapesort/ShapeSort6-v1": "6 shapes (+ diamond, ring), 6 colors (+ purple, orange), 6 bins a stage.",
    "shapesort/ShapeSortQueue-v0": "The next two objects are shown, and each starts where the last was dropped.",
    "shapesort/ShapeSortContinuous-v1": (
        "`Box(-1, 1, (2,))` actions: move × 20 px, and drop when the second value is > 0."
    ),
    "shapesort/ShapeSortPixels-v0": "RGB frames drawn with numpy (no pygame, no display) instead of the vector.",
}

#: The docstring's sections, and the Variants section's notes, that the pages are made from.
SECTIONS = ("Description", "Action space", "Rewards", "Starting state", "Info", "Variants", "Version History")
NOTES = ("Observation (pixels)", "Actions (continuous)", "Starting state (queue)", "Curriculum", "Info")

#: Every keyword argument of the env and the values it accepts; a new one must be added here.
ACCEPTS: dict[str, str] = {
    "render_mode": '`None`, `"human"` (a pygame window) or `"rgb_array"` (off-screen frames)',
    "max_trials": "a positive integer: the trials of an episode",
    "attributes": f"any of {', '.join(f'`{a}`' for a in ATTRIBUTE_VALUES)}, each once, in sort order",
    "n_bins": f"an integer in 2..{max(len(v) for v in ATTRIBUTE_VALUES.values())}: bins a stage",
    "queue": f"an integer in 0..{MAX_QUEUE}: upcoming objects shown",
    "show_trial_right": "`True`: the observation ends with 1 while the trial's drops were all right",
    "continuous": "`True` for `Box(-1, 1, (2,))` actions, `False` for `Discrete(3)`",
    "obs_type": " or ".join(f"`{t}`" for t in OBS_TYPES),
    "frame_size": f"an integer in {MIN_FRAME}..{MAX_FRAME}: the side of a pixel observation (pixels only)",
    "level": "an integer in 1..{stages}: the stages sorted (curriculum); `None`: all {stages}",
    "max_steps": f"a positive integer: the time limit in steps; `None`: {STEPS_PER_STAGE_LIMIT} a stage a trial",
}


def _sentence(text: str) -> str:
    """A docstring's note, which follows a bold label there, as a paragraph of its own."""
    return text[:1].upper() + text[1:]


def _value(value: Any) -> str:
    return f"`{value!r}`"


def _markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return [*lines, *("| " + " | ".join(row) + " |" for row in rows), ""]


def _figure(env_id: str, entry: dict[str, Any]) -> list[str]:
    """The GIF, with a caption that says whose policy it shows."""
    episode = f"one episode of {entry['trials']} trials, on the held-out evaluation seed {entry['seed']}"
    if entry["policy"] == "trained":
        steps = f", {entry['train_env_steps']:,} env steps" if "train_env_steps" in entry else ""
        caption = (
            f"The greedy policy of a Double DQN trained on this id with the default preset and seed "
            f"{entry['train_seed']} until the default's stop{steps} (`shapesort-train --env {env_id} --seed "
            f"{entry['train_seed']}`, whose `--episodes auto` budget reaches it), recorded the way "
            f"`shapesort-eval --record` records: {episode}."
        )
    else:
        caption = (
            "**The oracle, not a learner:** a scripted perfect sorter "
            "({py:func}`~shapesort.rules.baselines.oracle_for`) that moves toward each stage's bin and drops "
            f"inside it, recorded from `rgb_array` frames: {episode}."
        )
    player = "a trained Double DQN" if entry["policy"] == "trained" else "the oracle"
    lines = ["```{figure} ../_static/envs/" + entry["file"], f":alt: {short_name(env_id)}, played by {player}"]
    return [*lines, ":width: 400px", "", caption, "```", ""]


def _overview(env_id: str, env: Any) -> list[str]:
    inner = env.unwrapped
    rows = [
        ("Id", f"`{env_id}`"),
        ("Action space", f"`{inner.action_space}`"),
        ("Observation space", f"`{inner.observation_space}`"),
        ("Stages", ", ".join(inner.task.attributes)),
        ("Bins a stage", str(inner.task.n_bins)),
        ("Best episode return", f"{inner.best_return:g} (`env.unwrapped.best_return`)"),
        ("Time limit", f"{env.spec.max_episode_steps} steps (`env.spec.max_episode_steps`)"),
        ("Make", f'`gym.make("{env_id}")`'),
    ]
    return _markdown_table(("", ""), rows)


def _stages(task: Any) -> list[str]:
    """Each stage's attribute and bins, with the x range each bin covers."""
    n = task.n_bins
    edges = "`[200 i, 200 i + 200)`" if n == 4 else f"`[{WIDTH} i / {n}, {WIDTH} (i + 1) / {n})`"
    rows = [
        (str(stage), name, ", ".join(f"{i} {value}" for i, value in enumerate(task.values[name])))
        for stage, name in enumerate(task.attributes)
    ]
    lines = ["## Stages and bins", ""]
    lines += [f"Bin `i` covers `x` in {edges}; `x = {WIDTH}`, the right wall, counts as the last bin.", ""]
    return [*lines, *_markdown_table(("Stage", "Sorts by", "Bins, in order"), rows)]


def _observation(env: Any, notes: dict[str, str], entry: dict[str, Any]) -> list[str]:
    inner, task = env.unwrapped, env.unwrapped.task
    lines = ["## Observation space", "", f"`{inner.observation_space}`.", ""]
    if inner.obs_type == "pixels":
        lines += [_sentence(notes["Observation (pixels)"]), ""]
        if "observation_file" in entry:  # what the learner sees, beside the scene the GIF above shows
            size, zoom = inner.observation_space.shape[0], entry["observation_zoom"]
            side = size * zoom
            caption = (
                f"The observations of the episode above, as the agent sees them ({size} px square, shown {zoom}x)."
            )
            lines += ["```{figure} ../_static/envs/" + entry["observation_file"], ":alt: the pixel observations"]
            lines += [f":width: {side}px", "", caption, "```", ""]
        return lines
    stages = task.stages
    stage_values = ", ".join(str(Fraction(s, stages - 1)) for s in range(stages)) if stages > 1 else "0"
    rows = [("0", f"stage / {stages - 1}: {', '.join(task.attributes)}" if stages > 1 else "stage", stage_values)]
    for stage, name in enumerate(task.attributes):
        start = 1 + stage * task.n_bins
        rows.append((f"{start}-{start + task.n_bins - 1}", f"{name} one-hot: {', '.join(task.values[name])}", "{0, 1}"))
    rows.append((str(task.x_index), f"normalized position `x / {WIDTH}`", "[0, 1]"))
    for slot in range(task.queue):
        start = task.x_index + 1 + slot * task.block
        rows.append((f"{start}-{start + task.block - 1}", f"queued object {slot + 1}: the one-hots above", "{0, 1}"))
    if task.trial_right_index is not None:
        rows.append((str(task.trial_right_index), "1 while every drop of the trial so far was right", "{0, 1}"))
    lines += _markdown_table(("Index", "Observation", "Values"), rows)
    if task.queue:
        lines += ["A queue slot past the episode's last trial is all zeros.", ""]
    return lines


def _actions(env: Any, sections: dict[str, str], notes: dict[str, str]) -> list[str]:
    # both texts open with the space itself
    text = notes["Actions (continuous)"] if env.unwrapped.continuous else sections["Action space"]
    return ["## Action space", "", text, ""]


def _rewards(env: Any, sections: dict[str, str]) -> list[str]:
    task, inner = env.unwrapped.task, env.unwrapped
    if task.is_v0_layout:
        return ["## Rewards", "", sections["Rewards"], ""]
    last = task.attributes[-1]
    trial_best = task.trial_best_return()
    return [
        "## Rewards",
        "",
        f"- A drop at any stage: {CORRECT_REWARD:+g} into the right bin, {WRONG_REWARD:+g} otherwise.",
        f"- The trial's last drop (stage {task.stages - 1}, {last}) pays {BOTH_CORRECT_BONUS:+g} more when every "
        f"drop of the trial was right: a fully correct trial pays {trial_best:g}.",
        f"- A move pays 0. The best episode return is {trial_best:g} × `max_trials` "
        f"({inner.best_return:g} with the default {DEFAULT_TRIALS}).",
        "",
    ]


def _episode_end(env_id: str, env: Any) -> list[str]:
    task = env.unwrapped.task
    per_trial = STEPS_PER_STAGE_LIMIT * task.stages
    limit = env.spec.max_episode_steps
    return [
        "## Episode end",
        "",
        f"- **Termination**: after the last drop of trial `max_trials`: that of stage {task.stages - 1}, or of "
        "the last stage that `level` sorts.",
        f"- **Truncation**: the env's own, {STEPS_PER_STAGE_LIMIT} steps a stage a trial, {per_trial} a trial: "
        f'`gym.make("{env_id}")` truncates at {limit} steps ({DEFAULT_TRIALS} trials), and at {per_trial} T with '
        "`max_trials=T` (the kwargs that change the stages change it too), or at `max_steps=N`. "
        "`env.spec.max_episode_steps` says the limit, and `gym.make`'s `max_episode_steps=N` adds a `TimeLimit` "
        "that can cut it shorter.",
        "- A truncation is not a terminal state: learners should bootstrap through it.",
        "",
    ]


def _info(env: Any, sections: dict[str, str], notes: dict[str, str]) -> list[str]:
    _, info = env.reset(seed=0)
    lines = ["## Info", "", sections["Info"], ""]
    if not env.unwrapped.task.is_v0_layout:
        lines += [f"In this variant: {notes['Info']}", ""]
    return [*lines, "The keys, in order: " + ", ".join(f"`{key}`" for key in info) + ".", ""]


def _arguments(env_id: str, stages: int, notes: dict[str, str]) -> list[str]:
    fixed = VARIANTS[env_id]
    parameters = inspect.signature(ShapeSortEnv).parameters
    missing = sorted(set(parameters) - set(ACCEPTS))
    if missing:
        raise SystemExit(f"gen_env_pages.py: ACCEPTS has no entry for ShapeSortEnv's argument {missing[0]!r}")
    rows = [
        (f"`{name}`", _value(p.default), _value(fixed.get(name, p.default)), ACCEPTS[name].format(stages=stages))
        for name, p in parameters.items()
    ]
    fixed_text = ", ".join(f"`{k}={v!r}`" for k, v in fixed.items()) or "none: the class's defaults"
    return [
        "## Arguments",
        "",
        f"This id fixes {fixed_text}. `gym.make` kwargs override them: "
        f'`gym.make("{env_id}", render_mode="rgb_array", max_trials=3)`. A bad value raises '
        "{py:class}`~shapesort.errors.EnvOptionError` (a `ValueError`) that names it.",
        "",
        *_markdown_table(("Argument", "Class default", "This id", "Accepts"), rows),
        f"**Curriculum**: {notes['Curriculum']}",
        "",
    ]


def _learners(env_id: str, env: Any) -> list[str]:
    inner = env.unwrapped
    if inner.continuous:
        text = (
            f"`shapesort-train --env {env_id}` trains the in-package Soft Actor-Critic on it (`--algo auto` picks "
            "it for continuous actions; the Double DQN needs discrete ones): "
            "[Soft Actor-Critic](../learners.md#soft-actor-critic). `benchmarks/actor_critic.py` trains "
            "Stable-Baselines3's SAC on it: [actor-critic baselines](../results.md#actor-critic-baselines)."
        )
    elif inner.obs_type == "pixels":
        text = (
            f"`shapesort-train --env {env_id}` trains the Double DQN through a small CNN; frames stay uint8 in the "
            "replay buffer. Measured: [the DQN on pixels](../results.md#the-dqn-on-pixels)."
        )
    else:
        text = (
            f"`shapesort-train --env {env_id}` trains the Double DQN (an MLP) on it. Measured: "
            "[the difficulty ladder](../results.md#the-difficulty-ladder)."
        )
    return ["## Learners", "", text, "", "See [Training](../training.md) for the learner's settings.", ""]


def env_page(env_id: str, sections: dict[str, str], entry: dict[str, Any]) -> str:
    """The Markdown page of one registered id."""
    notes = variant_notes(sections["Variants"])
    env = shapesort.make_env(env_id)
    task = env.unwrapped.task
    base = env_id == ENV_ID
    description = [sections["Description"], ""]
    if not base:  # the docstring describes v0, the game each variant changes
        description = ["The family's base game, ShapeSort-v0:", "", *description]
        description += [f"**What this id changes:** {SUMMARIES[env_id]}", ""]
    starting = [sections["Starting state"], ""]
    if task.queue:
        starting += [f"With a queue: {notes['Starting state (queue)']}", ""]
    lines = [HEADER, "", f"# {short_name(env_id)}", "", SUMMARIES[env_id], "", *_figure(env_id, entry)]
    lines += [*_overview(env_id, env), "## Description", "", *description, *_stages(task)]
    lines += [*_observation(env, notes, entry), *_actions(env, sections, notes), *_rewards(env, sections)]
    lines += ["## Starting state", "", *starting, *_episode_end(env_id, env), *_info(env, sections, notes)]
    lines += [*_arguments(env_id, task.stages, notes), *_learners(env_id, env)]
    if base or env_id in SUPERSEDED.values():  # the docstring's history: v0's, and the -v1 ids'
        lines += ["## Version history", "", sections["Version History"], ""]
    env.close()
    return "\n".join(lines).rstrip() + "\n"


def index_page(manifest: dict[str, dict[str, Any]]) -> str:
    """The table of the newest version of every id."""
    rows = []
    for env_id in LATEST_IDS:
        env = shapesort.make_env(env_id)
        inner = env.unwrapped
        rows.append(
            (
                f"[{short_name(env_id)}]({slug(env_id)}.md)",
                SUMMARIES[env_id],
                f"`{inner.observation_space}`",
                f"`{inner.action_space}`",
                f"{inner.best_return:g}",
                str(env.spec.max_episode_steps),
                manifest[env_id]["policy"],
            )
        )
        env.close()
    header = ("Id", "What changes", "Observation", "Actions", "Best return", "Time limit", "GIF shows")
    return "\n".join(
        [
            HEADER,
            "",
            "# Environments",
            "",
            f"One env class, {{py:class}}`~shapesort.ShapeSortEnv`, behind {len(LATEST_IDS)} ids, as "
            "MiniGrid registers its variants, each in its newest version. `import shapesort` registers them, in the "
            "`shapesort/` namespace.",
            "",
            "Superseded, and still registered so that their runs and checkpoints load (`gym.make` calls them out "
            "of date): " + "; ".join(f"`{old}` by `{new}`" for old, new in SUPERSEDED.items()) + ".",
            "",
            f"The rules hold stage by stage in every one: {CORRECT_REWARD:+g} or {WRONG_REWARD:+g} a drop, and "
            f"{BOTH_CORRECT_BONUS:+g} more on a trial's last drop when every drop of the trial was right, so a trial "
            f"with S stages is worth at most {CORRECT_REWARD:g} S + {BOTH_CORRECT_BONUS:g}; the time limit is "
            f"{STEPS_PER_STAGE_LIMIT} steps a stage a trial. `gym.make` kwargs override each id's own.",
            "",
            *_markdown_table(header, rows),
            f"The time limit is that of the default {DEFAULT_TRIALS} trials; `gym.make` scales it with `max_trials` "
            "and the stages. A GIF marked *oracle* shows a scripted perfect sorter, not a learner.",
            "",
            "```{toctree}",
            ":hidden:",
            "",
            *(slug(env_id) for env_id in LATEST_IDS),
            "```",
            "",
        ]
    )


def expected_pages(manifest: dict[str, dict[str, Any]]) -> dict[Path, str]:
    """Every page this script writes, by path, from the GIFs' ``manifest``."""
    sections = docstring_sections(ShapeSortEnv)
    notes = variant_notes(sections.get("Variants", ""))
    for name, found in [*((f"## {s}", s in sections) for s in SECTIONS), *((f"**{n}**", n in notes) for n in NOTES)]:
        if not found:
            raise SystemExit(f"ShapeSortEnv's docstring has no {name}, which the env pages are made from")
    for env_id in LATEST_IDS:
        if env_id not in SUMMARIES:
            raise SystemExit(f"gen_env_pages.py: SUMMARIES has no line for {env_id}")
        if env_id not in manifest or not (GIFS / manifest[env_id]["file"]).is_file():
            raise SystemExit(f"no GIF for {env_id}: run python docs/_scripts/gen_gifs.py first")
    pages = {ENV_PAGES / f"{slug(env_id)}.md": env_page(env_id, sections, manifest[env_id]) for env_id in LATEST_IDS}
    pages[ENV_PAGES / "index.md"] = index_page(manifest)
    return pages


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a page is stale or extra")
    args = parser.parse_args(argv)
    manifest = read_manifest()
    pages = expected_pages(manifest)
    extra = sorted(set(ENV_PAGES.glob("*.md")) - set(pages))
    shown = {name for entry in manifest.values() for name in entry_files(entry)}
    extra += sorted(path for path in GIFS.glob("*.gif") if path.name not in shown)  # no page shows it
    stale = [path for path, text in pages.items() if not path.is_file() or path.read_text(encoding="utf-8") != text]
    if args.check:
        for path in stale:
            print(f"stale: {path.relative_to(ENV_PAGES.parent.parent)}", file=sys.stderr)
        for path in extra:
            print(f"not generated (remove it): {path.relative_to(ENV_PAGES.parent.parent)}", file=sys.stderr)
        if stale or extra:
            print("run: python docs/_scripts/gen_env_pages.py", file=sys.stderr)
            return 1
        return 0
    ENV_PAGES.mkdir(parents=True, exist_ok=True)
    for path in stale:
        path.write_text(pages[path], encoding="utf-8")
        print(f"wrote {path.relative_to(ENV_PAGES.parent.parent)}")
    for path in extra:
        path.unlink()
        print(f"removed {path.relative_to(ENV_PAGES.parent.parent)} (no page of the newest ids uses it)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
