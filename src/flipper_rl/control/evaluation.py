"""Seeded evaluation of a controller: the one episode loop and the one result format.

Everything that runs episodes to score them goes through :func:`run_episode` and
:func:`summarize`: ``flipper-rl eval``, the evaluations inside training runs, the
benchmarks and the results tables. A controller has ``reset(seed)`` and
``act(obs, env) -> action`` (``env`` is the unwrapped env; only controllers that read
the true state use it). On the stairs env every field is filled; on another
Gymnasium env (Pendulum-v1) the stairs-specific ones are None, and success / flips
are read from the usual ``info`` keys when the env reports them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from flipper_rl import ENV_ID

SUCCESS_KEYS = ("goal_reached", "success", "is_success")
"""``info`` keys read (at the last step of an episode) as "reached the goal"."""
FLIP_KEYS = ("flipped", "flip")
"""``info`` keys read (at the last step of an episode) as "the robot flipped"."""


def info_flag(info: dict[str, Any], keys: tuple[str, ...]) -> bool | None:
    """First of ``keys`` present in ``info`` as a bool, None if the env reports none."""
    for key in keys:
        if key in info:
            return bool(info[key])
    return None


@dataclass
class EpisodeResult:
    """Outcome of one episode.

    Attributes:
        seed: Seed the episode was reset with.
        success: Reached the goal (None: the env does not say).
        flipped: Flipped over (None: the env does not say).
        episode_return: Sum of rewards.
        steps: Control steps taken.
        climbed_fraction: At the end, the share of the flight's height gained (a flight up) or of
            the way to the goal line (a course), 0..1 (stairs env only).
        time_to_goal_s: Simulated time to the goal (None if not reached).
        mean_sq_gyro: Mean over steps of |gyro|^2, (rad/s)^2: the smoothness measure (stairs env only).
        rise_m: Rise of the flight (stairs env only).
        tread_m: Tread of the flight (stairs env only).
        num_steps: Steps of the flight (stairs env only).
        friction: Friction of the terrain (stairs env only).
        terrain_kind: ``stairs-up``, ``stairs-down``, ``curb``, ``ramp`` or ``mixed`` (stairs env only).
        flip_direction: ``back``, ``nose`` or ``side`` when it flipped (stairs env only).
        flip_axis: ``roll`` or ``pitch`` when it flipped: the angle that took the chassis past the
            flip limit (:func:`~flipper_rl.envs.observation.flip_axis`; stairs env only).
        min_stability_margin_deg: Smallest tip-over margin over the episode's steps (force-angle
            measure, :mod:`flipper_rl.sim.stability`; stairs env only).
        min_sustained_margin_deg: Smallest margin held for a second (``SUSTAIN_STEPS`` steps) over the
            episode (stairs env only).
        robot: Name of the robot description (stairs env only).
        max_tilt_deg: The episode's largest chassis tilt from upright (stairs env only): the measure that
            separates a pivot over a nosing from a chair going over (:mod:`flipper_rl.sim.costs`).
        physics_failure: The simulation diverged and ended the episode (stairs env only): neither a
            success nor a flip, counted apart.
        guard_steps: Control steps a tip-over guard held the chair or the edge governor capped its belts
            (``active_steps`` of the outermost wrapper, :mod:`flipper_rl.control.guarded`,
            :mod:`flipper_rl.control.edge_governed`; None without either).
        comfort_av_mps2: ISO 2631-1 point vibration total value at the seat (weighted RMS of the three
            axes, :mod:`flipper_rl.sim.comfort`; stairs env only). comfort_vdv_z_mps175: vertical VDV.
        comfort_crest_factor: Largest crest factor of the three weighted axes.
        peak_jerk_mps3: Peak vertical jerk at the seat. peak_seat_pitch_deg: The seat's largest pitch
            from level. peak_seat_pitch_rate_deg_s: Its largest pitch rate.
    """

    seed: int
    success: bool | None
    flipped: bool | None
    episode_return: float
    steps: int
    climbed_fraction: float | None = None
    time_to_goal_s: float | None = None
    mean_sq_gyro: float | None = None
    rise_m: float | None = None
    tread_m: float | None = None
    num_steps: int | None = None
    friction: float | None = None
    terrain_kind: str | None = None
    flip_direction: str | None = None
    min_stability_margin_deg: float | None = None
    min_sustained_margin_deg: float | None = None
    robot: str | None = None
    comfort_av_mps2: float | None = None
    comfort_vdv_z_mps175: float | None = None
    comfort_crest_factor: float | None = None
    peak_jerk_mps3: float | None = None
    peak_seat_pitch_deg: float | None = None
    peak_seat_pitch_rate_deg_s: float | None = None
    max_tilt_deg: float | None = None
    physics_failure: bool | None = None
    flip_axis: str | None = None
    guard_steps: int | None = None


def _wrapped_in(env: gym.Env, cls: type) -> bool:
    """Whether a wrapper of class ``cls`` is in ``env``'s chain."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, cls):
            return True
        env = env.env
    return False


def run_episode(env: gym.Env, controller, seed: int, options: dict | None = None,
                on_step: Callable[[Any, np.ndarray, dict], None] | None = None) -> EpisodeResult:
    """Run one episode of ``controller`` on a (wrapped) env.

    Args:
        env: The env (as ``gymnasium.make`` returns it).
        controller: Has ``reset(seed)`` and ``act(obs, unwrapped_env)``.
        seed: Seed of ``env.reset`` and of the controller's own draws.
        options: ``env.reset`` options (e.g. ``{"stairs": StairSpec}``).
        on_step: Called as ``on_step(obs, action, info)`` after every step (e.g. to record actions).
    """
    base = env.unwrapped
    seat = None
    if hasattr(base, "physics_hooks"):
        from flipper_rl.envs.seat_log import SeatComfort

        if not _wrapped_in(env, SeatComfort):
            # the passenger's ride at the physics rate, in the last step's info; a wrapper of this
            # episode only (the caller's env is not changed, and not closed with it)
            env = seat = SeatComfort(env)
    controller.reset(seed)
    obs, info = env.reset(seed=seed, options=options)
    ret, steps, sq_gyro = 0.0, 0, 0.0
    try:
        while True:
            action = controller.act(obs, base)
            obs, reward, terminated, truncated, info = env.step(action)
            ret += float(reward)
            steps += 1
            sq_gyro += float(info.get("sq_gyro", 0.0))
            if on_step is not None:
                on_step(obs, action, info)
            if terminated or truncated:
                break
    finally:
        if seat is not None:
            seat.log.detach()  # also when the controller raised: no recorder stays on the env
    comfort = info.get("comfort")
    success = info_flag(info, SUCCESS_KEYS)
    terrain = info.get("terrain", info.get("stairs"))
    result = EpisodeResult(seed=seed, success=success, flipped=info_flag(info, FLIP_KEYS),
                           episode_return=ret, steps=steps, guard_steps=getattr(controller, "active_steps", None))
    if "time_s" in info and success:
        result.time_to_goal_s = float(info["time_s"])
    if "sq_gyro" in info:
        result.mean_sq_gyro = sq_gyro / steps
    if "climbed_fraction" in info:
        result.climbed_fraction = float(info["climbed_fraction"])
    if "min_stability_margin_deg" in info:
        result.min_stability_margin_deg = info["min_stability_margin_deg"]
        result.min_sustained_margin_deg = info.get("min_sustained_margin_deg")
        result.robot = info.get("robot")
        result.max_tilt_deg = info.get("max_tilt_deg")
        result.physics_failure = info.get("physics_failure")
    if comfort is not None:
        result.comfort_av_mps2, result.comfort_vdv_z_mps175 = comfort["av_mps2"], comfort["vdv_mps175"][2]
        result.comfort_crest_factor = max(comfort["crest_factor"])
        result.peak_jerk_mps3 = comfort["peak_jerk_mps3"]
        result.peak_seat_pitch_deg = comfort["peak_seat_pitch_deg"]
        result.peak_seat_pitch_rate_deg_s = comfort["peak_seat_pitch_rate_deg_s"]
    if terrain is not None:
        result.friction, result.terrain_kind = terrain.friction, terrain.kind
        result.flip_direction = info.get("flip_direction")
        result.flip_axis = info.get("flip_axis")
        if hasattr(terrain, "rise_m"):  # a flight up (StairSpec)
            result.rise_m, result.tread_m, result.num_steps = terrain.rise_m, terrain.tread_m, terrain.num_steps
    return result


def _mean(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def _min(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.min(values)) if values else None


def _max(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.max(values)) if values else None


def _flip_over(result: EpisodeResult, axis: str) -> float | None:
    """1.0 if the episode flipped over ``axis`` (``roll`` / ``pitch``), 0.0 if not, None off the stairs env."""
    if result.flipped is None or result.terrain_kind is None:
        return None
    return float(bool(result.flipped) and result.flip_axis == axis)


def summarize(results: list[EpisodeResult]) -> dict:
    """Aggregate metrics over episodes (the JSON that ``flipper-rl eval --json`` prints).

    Rates and means the env gives no data for are None. ``roll_over_rate`` and ``pitch_over_rate`` split
    ``flip_rate`` by the angle that took the chassis over (:attr:`EpisodeResult.flip_axis`); they come
    last, so that every earlier key stays where it was. ``guard_rate`` (behind a tip-over guard or the edge
    governor only): the share of episodes in which it took over (the governor: slowed the belts).
    """
    if not results:
        raise ValueError("summarize needs at least one episode result")
    flags = {"success_rate": [r.success for r in results], "flip_rate": [r.flipped for r in results],
             "physics_failure_rate": [r.physics_failure for r in results]}
    return {
        "episodes": len(results),
        **{k: _mean([None if f is None else float(f) for f in v]) for k, v in flags.items()},
        "mean_return": float(np.mean([r.episode_return for r in results])),
        "std_return": float(np.std([r.episode_return for r in results])),
        "mean_climbed_fraction": _mean([r.climbed_fraction for r in results]),
        "mean_time_to_goal_s": _mean([r.time_to_goal_s for r in results]),
        "mean_sq_gyro": _mean([r.mean_sq_gyro for r in results]),
        "mean_episode_steps": float(np.mean([r.steps for r in results])),
        "min_stability_margin_deg": _min([r.min_stability_margin_deg for r in results]),
        "min_sustained_margin_deg": _min([r.min_sustained_margin_deg for r in results]),
        "max_tilt_deg": _max([r.max_tilt_deg for r in results]),
        "mean_comfort_av_mps2": _mean([r.comfort_av_mps2 for r in results]),
        "mean_comfort_vdv_z_mps175": _mean([r.comfort_vdv_z_mps175 for r in results]),
        "max_comfort_crest_factor": _max([r.comfort_crest_factor for r in results]),
        "mean_peak_jerk_mps3": _mean([r.peak_jerk_mps3 for r in results]),
        "max_seat_pitch_deg": _max([r.peak_seat_pitch_deg for r in results]),
        "max_seat_pitch_rate_deg_s": _max([r.peak_seat_pitch_rate_deg_s for r in results]),
        "roll_over_rate": _mean([_flip_over(r, "roll") for r in results]),
        "pitch_over_rate": _mean([_flip_over(r, "pitch") for r in results]),
        # behind a tip-over guard only, so that every unguarded summary stays as it was
        **({"guard_rate": _mean([None if r.guard_steps is None else float(r.guard_steps > 0) for r in results])}
           if any(r.guard_steps is not None for r in results) else {}),
    }


def evaluate_env(env: gym.Env, controller, episodes: int, seed: int,
                 episode_options: Callable[[int], dict | None] | None = None,
                 progress: bool = False) -> tuple[dict, list[EpisodeResult]]:
    """Run ``episodes`` episodes seeded ``seed, seed+1, ...`` on an existing env.

    Returns:
        The summary dict and the per-episode results.
    """
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} must be a whole number >= 1")
    results: list[EpisodeResult] = []
    bar = tqdm(range(episodes), desc="eval", unit="ep", disable=not progress, leave=False)
    for i in bar:
        s = seed + i
        results.append(run_episode(env, controller, s, episode_options(s) if episode_options else None))
        if results[-1].success is not None:
            bar.set_postfix(success=f"{np.mean([bool(r.success) for r in results]):.2f}")
    return summarize(results), results


def evaluate(
    make_controller: Callable[[int], object],
    episodes: int,
    seed: int = 0,
    env_kwargs: dict | None = None,
    episode_options: Callable[[int], dict | None] | None = None,
    progress: bool = True,
    env_id: str = ENV_ID,
) -> tuple[dict, list[EpisodeResult]]:
    """Evaluate a controller on ``episodes`` episodes seeded ``seed, seed+1, ...``.

    Args:
        make_controller: Builds the controller from a seed (for its own random draws).
        episodes: Number of episodes (>= 1).
        seed: Seed of the first episode.
        env_kwargs: Arguments of ``gymnasium.make(env_id, ...)``.
        episode_options: Per-episode ``reset`` options from the episode's seed (e.g. a held-out
            flight); None uses the env's terrain.
        progress: Show a progress bar.
        env_id: Gymnasium id (default: the stairs env).

    Returns:
        The summary dict and the per-episode results.
    """
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} must be a whole number >= 1")
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        return evaluate_env(env, make_controller(seed), episodes, seed, episode_options, progress)
    finally:
        env.close()
