"""Write ``docs/_static/envs/<slug>.gif`` for the newest version of every id, and the manifest of whose they are.

Each GIF is one short greedy episode, drawn from ``rgb_array`` frames as ``shapesort-eval
--record`` draws them, on the held-out evaluation seed. An id named with ``--train`` is trained
first (the default preset, seed 0, until the default's stop, at most ``TRAIN_CAP`` env steps)
and its GIF shows the trained Double DQN; every other id shows the oracle, a scripted perfect
sorter, and its page says so. The manifest keeps each id's entry until that id is recorded again, so one id can be
redone alone. The committed GIFs were made with::

    python docs/_scripts/gen_gifs.py --train shapesort/ShapeSort-v0 --train shapesort/ShapeSort6-v1 \
        --train shapesort/ShapeSortSize-v1 --train shapesort/ShapeSortTexture-v1 \
        --train shapesort/ShapeSortPixels-v0

and one id is redone with, say::

    python docs/_scripts/gen_gifs.py --train shapesort/ShapeSort-v0 --only shapesort/ShapeSort-v0

Then run ``python docs/_scripts/gen_env_pages.py``: the pages say whose each GIF is.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from common import GIFS, entry_files, read_manifest, slug, write_manifest

import shapesort
from shapesort.rules.baselines import oracle_for
from shapesort.rules.spec import DEFAULT_EVAL_SEED, DROP, LATEST_IDS, LEFT, VARIANTS
from shapesort.tools.recording import write_video

#: Trials in a recorded episode: enough to see both kinds of drop a few times, few enough that a
#: GIF of a four-stage scene stays a few hundred kB.
TRIALS = 3
#: Frames per second and the downscale from the 800 px wide scene, as ``--record`` writes them.
FPS = 10
SCALE = 0.5
#: A pixel observation is 64 px square: shown 3 times as large, nearest-neighbour, it stays sharp.
OBSERVATION_ZOOM = 3

Frames = list[np.ndarray]


def _continuous(action: int) -> np.ndarray:
    """A discrete action as the continuous variant's ``[move, drop]``."""
    if action == DROP:
        return np.array([0.0, 1.0], dtype=np.float32)
    return np.array([-1.0 if action == LEFT else 1.0, -1.0], dtype=np.float32)


def record_oracle(env_id: str) -> tuple[Frames, dict[str, Any]]:
    """One episode of the oracle on ``env_id``, and what it scored.

    The oracle reads vector observations. For an id that observes pixels it reads those of a
    twin vector env, reset with the same seed and sent the same actions: the objects come from
    the same draws, since how the env is seen does not touch its random stream. The pixel
    observations themselves are kept too (``entry["observations"]``), for a GIF of what a
    learner of that id sees.
    """
    env = shapesort.make_env(env_id, max_trials=TRIALS, render_mode="rgb_array")
    inner = env.unwrapped
    pixels = inner.obs_type == "pixels"
    twin = shapesort.make_env(env_id, max_trials=TRIALS, obs_type="vector") if pixels else None
    policy = oracle_for(inner.task)
    obs, _ = env.reset(seed=DEFAULT_EVAL_SEED)
    seen = [obs]
    if twin is not None:
        obs, _ = twin.reset(seed=DEFAULT_EVAL_SEED)
    frames, total, done = [env.render()], 0.0, False
    while not done:
        action = int(policy(obs)[0])
        step = _continuous(action) if inner.continuous else action
        obs, reward, terminated, truncated, info = env.step(step)
        seen.append(obs)
        if twin is not None:
            obs, *_, twin_info = twin.step(step)
            assert twin_info["x"] == info["x"], "the twin env left the recorded one"
        frames.append(env.render())
        total += float(reward)
        done = terminated or truncated
    env.close()
    if twin is not None:
        twin.close()
    entry: dict[str, Any] = {"policy": "oracle", "return": total, "best_return": inner.best_return}
    if pixels:
        entry["observations"] = seen
    return frames, entry


#: The most env steps a GIF's learner trains: the ladder's cap for the variants that need most.
TRAIN_CAP = 400_000


def record_trained(env_id: str, log: Callable[[str], None]) -> tuple[Frames, dict[str, Any]]:
    """Train ``env_id`` with the default preset (seed 0), then record its greedy policy.

    The recording is ``shapesort-eval --record``'s: :func:`shapesort.evaluate` with an
    ``on_frame`` that keeps each rgb_array frame. A run that ends unsolved is an error: a GIF
    labelled as a learner's must show a learner that solved the task.
    """
    from shapesort import TrainConfig, evaluate, load_policy, train

    with tempfile.TemporaryDirectory(prefix="shapesort-gif-") as folder:
        # until the default's stop (the best return on near-shortest paths), as the ladder runs
        # it: Texture takes some 300k env steps, past the default's 500 episodes
        config = TrainConfig.from_preset(
            "default", env=env_id, seed=0, checkpoint_dir=folder, progress=False, episodes=100_000,
            max_env_steps=TRAIN_CAP,
        )  # fmt: skip
        start = time.perf_counter()
        result = train(config, log=lambda line: None)
        seconds = time.perf_counter() - start
        log(f"{env_id}: trained in {seconds:.1f} s, {result.env_steps} env steps, stopped by {result.stopped_by}")
        if result.model_path is None or result.solved_env_steps is None:
            raise SystemExit(f"{env_id}: training stopped by {result.stopped_by} without solving; no GIF written")
        policy, _ = load_policy(result.model_path)
        frames: Frames = []
        actions: list[np.ndarray] = []

        def acting(batch: np.ndarray) -> np.ndarray:
            chosen = policy(batch)
            actions.append(chosen[0])
            return chosen

        metrics = evaluate(
            acting, env_id=env_id, episodes=1, max_trials=TRIALS, render_mode="rgb_array", on_frame=frames.append
        )
    entry: dict[str, Any] = {
        "policy": "trained",
        "return": metrics.mean_return,
        "best_return": metrics.best_return,
        "preset": "default",
        "train_seed": 0,
        "train_env_steps": result.env_steps,
    }
    if VARIANTS[env_id].get("obs_type") == "pixels":
        entry["observations"] = replay_observations(env_id, actions)
    return frames, entry


def replay_observations(env_id: str, actions: Sequence[np.ndarray]) -> Frames:
    """The observations of one evaluation episode, from its seed and the actions taken in it.

    The env is deterministic given its seed and the actions, so a fresh env replays the
    recorded episode exactly: every observation, the first and the last included, as
    :func:`record_oracle` keeps them.
    """
    env = shapesort.make_env(env_id, max_trials=TRIALS)
    obs, _ = env.reset(seed=DEFAULT_EVAL_SEED)
    seen = [obs]
    for step, action in enumerate(actions):
        obs, _, terminated, truncated, _ = env.step(int(action) if not env.unwrapped.continuous else action)
        seen.append(obs)
        if (terminated or truncated) != (step == len(actions) - 1):
            raise SystemExit(f"{env_id}: replaying the recorded actions did not end where the episode did")
    env.close()
    return seen


def write_gif(env_id: str, frames: Frames) -> Path:
    """Write ``frames`` as the id's GIF, as ``--record`` writes one."""
    GIFS.mkdir(parents=True, exist_ok=True)
    return write_video(frames, GIFS / f"{slug(env_id)}.gif", fps=FPS, scale=SCALE)


def write_observations(env_id: str, observations: Frames) -> Path:
    """Write a pixel id's observations as a GIF, each pixel shown as a square of ``OBSERVATION_ZOOM``."""
    zoomed = [np.repeat(np.repeat(obs, OBSERVATION_ZOOM, axis=0), OBSERVATION_ZOOM, axis=1) for obs in observations]
    return write_video(zoomed, GIFS / f"{slug(env_id)}-observation.gif", fps=FPS, scale=1)


def _ids(values: Sequence[str] | None, flag: str) -> list[str]:
    unknown = [v for v in values or () if v not in LATEST_IDS]
    if unknown:
        raise SystemExit(f"{flag} {unknown[0]}: not the newest version of an id: {', '.join(LATEST_IDS)}")
    return list(values or ())


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", action="append", metavar="ID", help="train this id and record the learner")
    parser.add_argument("--only", action="append", metavar="ID", help="record only these ids (default: all)")
    args = parser.parse_args(argv)
    trained, only = _ids(args.train, "--train"), _ids(args.only, "--only")
    if only and set(trained) - set(only):
        raise SystemExit(f"--train {sorted(set(trained) - set(only))[0]}: not among the --only ids, so not recorded")
    manifest = read_manifest()
    for env_id in set(manifest) - set(LATEST_IDS):  # a superseded id has no page, so its GIFs go with it
        for name in entry_files(manifest[env_id]):
            (GIFS / name).unlink(missing_ok=True)
        del manifest[env_id]

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    for env_id in only or LATEST_IDS:
        if env_id in trained:
            frames, entry = record_trained(env_id, log)
        else:
            frames, entry = record_oracle(env_id)
        if entry["return"] != entry["best_return"]:
            raise SystemExit(
                f"{env_id}: the {entry['policy']} policy returned {entry['return']:g} of {entry['best_return']:g}"
            )
        path = write_gif(env_id, frames)
        entry.update({"file": path.name, "frames": len(frames), "trials": TRIALS, "seed": DEFAULT_EVAL_SEED})
        if "observations" in entry:
            seen = write_observations(env_id, entry.pop("observations"))
            entry.update({"observation_file": seen.name, "observation_zoom": OBSERVATION_ZOOM})
        manifest[env_id] = entry
        log(f"{env_id}: {entry['policy']}, {len(frames)} frames, {path.stat().st_size // 1024} kB: {path}")
    write_manifest(manifest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
