"""Seeded evaluation of a controller: episodes, per-episode results and a summary."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from flipper_rl import ENV_ID


@dataclass
class EpisodeResult:
    """Outcome of one episode.

    Attributes:
        seed: Seed the episode was reset with.
        success: Reached the goal.
        flipped: Flipped over.
        episode_return: Sum of rewards.
        steps: Control steps taken.
        climbed_fraction: Share of the flight's height gained at the end, 0..1.
        time_to_goal_s: Simulated time to the goal (None if not reached).
        mean_sq_gyro: Mean over steps of |gyro|^2, (rad/s)^2: the smoothness measure.
        rise_m: Rise of the flight.
        tread_m: Tread of the flight.
        num_steps: Steps of the flight.
        friction: Friction of the flight.
    """

    seed: int
    success: bool
    flipped: bool
    episode_return: float
    steps: int
    climbed_fraction: float
    time_to_goal_s: float | None
    mean_sq_gyro: float
    rise_m: float
    tread_m: float
    num_steps: int
    friction: float


def run_episode(env: gym.Env, controller, seed: int, options: dict | None = None) -> EpisodeResult:
    """Run one episode of ``controller`` (``reset(seed)``, ``act(obs, env)``) on a wrapped env."""
    controller.reset(seed)
    obs, info = env.reset(seed=seed, options=options)
    base = env.unwrapped
    ret, steps, sq_gyro = 0.0, 0, 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(controller.act(obs, base))
        ret += reward
        steps += 1
        sq_gyro += info["sq_gyro"]
        if terminated or truncated:
            break
    stairs = info["stairs"]
    return EpisodeResult(
        seed=seed, success=bool(info["goal_reached"]), flipped=bool(info["flipped"]),
        episode_return=float(ret), steps=steps, climbed_fraction=float(info["climbed_fraction"]),
        time_to_goal_s=float(info["time_s"]) if info["goal_reached"] else None,
        mean_sq_gyro=sq_gyro / steps, rise_m=stairs.rise_m, tread_m=stairs.tread_m,
        num_steps=stairs.num_steps, friction=stairs.friction,
    )


def summarize(results: list[EpisodeResult]) -> dict:
    """Aggregate metrics over episodes (the JSON that ``flipper-rl eval --json`` prints)."""
    n = len(results)
    times = [r.time_to_goal_s for r in results if r.time_to_goal_s is not None]
    return {
        "episodes": n,
        "success_rate": sum(r.success for r in results) / n,
        "flip_rate": sum(r.flipped for r in results) / n,
        "mean_return": float(np.mean([r.episode_return for r in results])),
        "mean_climbed_fraction": float(np.mean([r.climbed_fraction for r in results])),
        "mean_time_to_goal_s": float(np.mean(times)) if times else None,
        "mean_sq_gyro": float(np.mean([r.mean_sq_gyro for r in results])),
        "mean_episode_steps": float(np.mean([r.steps for r in results])),
    }


def evaluate(
    make_controller: Callable[[int], object],
    episodes: int,
    seed: int = 0,
    env_kwargs: dict | None = None,
    episode_options: Callable[[int], dict | None] | None = None,
    progress: bool = True,
) -> tuple[dict, list[EpisodeResult]]:
    """Evaluate a controller on ``episodes`` episodes seeded ``seed, seed+1, ...``.

    Args:
        make_controller: Builds the controller from a seed (for its own random draws).
        episodes: Number of episodes (>= 1).
        seed: Seed of the first episode.
        env_kwargs: Arguments of ``gymnasium.make(ENV_ID, ...)``.
        episode_options: Per-episode ``reset`` options from the episode's seed (e.g. a held-out
            flight); None uses the env's terrain.
        progress: Show a progress bar.

    Returns:
        The summary dict and the per-episode results.
    """
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} must be a whole number >= 1")
    env = gym.make(ENV_ID, **(env_kwargs or {}))
    controller = make_controller(seed)
    results = []
    bar = tqdm(range(episodes), desc="eval", unit="ep", disable=not progress, leave=False)
    for i in bar:
        s = seed + i
        results.append(run_episode(env, controller, s, episode_options(s) if episode_options else None))
        bar.set_postfix(success=f"{np.mean([r.success for r in results]):.2f}")
    env.close()
    return summarize(results), results


def format_table(summary: dict, title: str) -> str:
    """A human-readable table of a summary."""
    rows = [
        ("episodes", f"{summary['episodes']}"),
        ("success rate", f"{summary['success_rate']:.2f}"),
        ("flip rate", f"{summary['flip_rate']:.2f}"),
        ("mean return", f"{summary['mean_return']:.1f}"),
        ("mean climbed fraction", f"{summary['mean_climbed_fraction']:.2f}"),
        ("mean time to goal (s)", "-" if summary["mean_time_to_goal_s"] is None
         else f"{summary['mean_time_to_goal_s']:.2f}"),
        ("mean squared gyro (rad/s)^2", f"{summary['mean_sq_gyro']:.4f}"),
    ]
    width = max(len(k) for k, _ in rows)
    lines = [title, "-" * (width + 12)]
    lines += [f"{k:<{width}}  {v:>9}" for k, v in rows]
    return "\n".join(lines)

