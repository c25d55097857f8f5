"""A run's own evaluations: the eval env, the terrains scored beside it, and which snapshot is best.

The eval env is the training env with ``eval_env_kwargs`` on top (:func:`~flipper_rl.training.envs.make_env`);
``EnvConfig.eval_also_terrains`` adds one env per named terrain, the eval env with only its terrain changed,
each scored on the same ``eval_episodes`` and seeds. On the stairs and terrain envs (which differ only in their
episode limits) each such terrain runs on the env its figures are published on
(:func:`~flipper_rl.sim.terrain.catalogue.env_id_for`: a flight up in 150 steps, anything else in 400), so that a
run on mixed courses judges its flights up as the benchmark does. The best snapshot is the one whose *worst* success
rate over all of them is highest (then the fewest flips on the worst terrain, then the eval env's return):
a run that keeps its best by one terrain alone can keep a snapshot that fails another (docs/results.md,
"Teacher-student from scratch"). With no terrains beside it the key is the eval env's success, flips and
return, as it always was.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from flipper_rl import ENV_ID, TERRAIN_ENV_ID
from flipper_rl.control.evaluation import evaluate_env
from flipper_rl.sim.terrain.catalogue import env_id_for
from flipper_rl.training.config import EnvConfig
from flipper_rl.training.envs import make_env


def snapshot_key(main: dict, also: dict[str, dict]) -> list[float]:
    """How good an evaluation is (greater is better): the worst success rate over the eval env's summary
    ``main`` and the summaries ``also``, then minus that terrain's flip rate, then ``main``'s mean return."""
    worst = min([main, *also.values()], key=lambda r: (r["success_rate"] or 0.0, -(r["flip_rate"] or 0.0)))
    return [worst["success_rate"] or 0.0, -(worst["flip_rate"] or 0.0), main["mean_return"]]


class RunEvaluator:
    """The envs a run's evaluations use (built at once, so that a terrain the env refuses is refused before
    the run writes anything).

    Args:
        cfg: The run's env section.
    """

    def __init__(self, cfg: EnvConfig) -> None:
        self.envs: dict[str, Any] = {}
        try:
            self.envs[""] = make_env(cfg, evaluation=True)
            for terrain in cfg.eval_also_terrains:
                env_id = env_id_for(terrain) if cfg.env_id in (ENV_ID, TERRAIN_ENV_ID) else cfg.env_id
                kwargs = {**cfg.eval_env_kwargs, "terrain": terrain}
                also = dataclasses.replace(cfg, env_id=env_id, eval_env_kwargs=kwargs)
                self.envs[terrain] = make_env(also, evaluation=True)
        except BaseException:
            self.close()
            raise

    def evaluate(self, controller, episodes: int, seed: int) -> tuple[dict, dict[str, dict], list[float]]:
        """Score ``controller`` on every env.

        Returns:
            The eval env's summary, the other terrains' summaries by name, and the snapshot's key (greater
            is better).
        """
        results = {name: evaluate_env(env, controller, episodes, seed)[0] for name, env in self.envs.items()}
        main = results.pop("")
        return main, results, snapshot_key(main, results)

    def close(self) -> None:
        for env in self.envs.values():
            env.close()
