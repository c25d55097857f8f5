"""Controllers by name: the reference controllers, the shipped pretrained policy, a run or a checkpoint.

This is what ``flipper-rl eval --policy``, ``video --policy`` and the benchmarks take.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym

from flipper_rl import ENV_ID, FLIPPER_ENV_IDS
from flipper_rl.agents.policies.actor import PolicyController, load_policy
from flipper_rl.control.shipped import PRETRAINED, policy_path, pretrained_dir, pretrained_path, shipped_policies
from flipper_rl.sim.robot_description import DEFAULT_ROBOT, load_robot
from flipper_rl.sim.robot_text import differences
from flipper_rl.storage import find_checkpoint, load_checkpoint, save_checkpoint

__all__ = ["PRETRAINED", "check_env_for", "controller_factory", "export_policy", "load_controller",
           "own_robot_kwargs", "pretrained_dir", "pretrained_path", "shipped_policies", "training_env_kwargs",
           "trained_robot", "trained_robot_map"]

OBSERVATION_KWARGS = ("proprioception", "actions")
"""Env arguments that change the observation or the action, so an evaluation must match the training run."""


def load_controller(spec: str) -> PolicyController:
    """A controller from a shipped name (``pretrained``, ``pretrained-dagger``, ...), a run directory or a
    checkpoint file.

    Raises:
        FileNotFoundError, CheckpointError: Nothing loadable there.
    """
    policy = load_policy(policy_path(spec))
    return PolicyController(policy, observation_kwargs(policy))


def _registered_kwargs(policy) -> dict:
    """The keywords the policy's training env id is registered with (none for an id not registered)."""
    registered = gym.registry.get(policy.env_id) if policy.env_id else None
    return dict(registered.kwargs) if registered is not None else {}


def training_env_kwargs(policy) -> dict:
    """The keywords the policy's training env was made with: its run's ``env_kwargs`` over those its env
    id is registered with (a run of ``flipper_rl/PassengerChair-v0`` stores only what it changed, not the
    robot, the levers or the proprioception the id brings), tuples as lists."""
    merged = {**_registered_kwargs(policy), **policy.env_kwargs}
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in merged.items()}


def observation_kwargs(policy) -> dict:
    """The env keywords of :data:`OBSERVATION_KWARGS` a learned policy was trained with: its run's, over
    those its env id is registered with (``flipper_rl/PassengerChair-v0`` has proprioception and every
    lever), so that it gets the same observation and action in any env."""
    return {k: v for k, v in training_env_kwargs(policy).items() if k in OBSERVATION_KWARGS}


def trained_robot(policy) -> str:
    """The robot a learned policy was trained on: its run's ``env_kwargs["robot"]``, else the robot its
    env id is registered with (``flipper_rl/PassengerChair-v0`` names one), else ``b-free`` (policies from
    before robot descriptions existed)."""
    return str(training_env_kwargs(policy).get("robot", DEFAULT_ROBOT))


def trained_robot_map(policy) -> str | None:
    """The map file of the URDF robot a learned policy was trained on (its run's ``env_kwargs["robot_map"]``),
    None for any other robot."""
    robot_map = training_env_kwargs(policy).get("robot_map")
    return None if robot_map is None else str(robot_map)


def own_robot_kwargs(policy) -> dict[str, str]:
    """The env kwargs that put a learned policy on the robot it was trained on: ``{"robot": ...}`` (and its
    ``robot_map`` for a URDF robot) where its run named a robot or trained on another than ``b-free``; empty
    where the env's own default is that robot. Whoever builds an env for a loaded policy adds these, so that
    a policy trained with ``--robot`` is not run on another robot's cameras or masses."""
    trained = trained_robot(policy)
    if "robot" not in policy.env_kwargs and trained == DEFAULT_ROBOT:
        return {}
    robot_map = trained_robot_map(policy)
    return {"robot": trained, **({} if robot_map is None else {"robot_map": robot_map})}


def check_robot_for(policy, spec: str, robot, allow_mismatch: bool = False, robot_map=None) -> None:
    """Refuse to run a learned policy on another machine than the one it was trained on: the robots'
    fingerprints (dimensions, masses but the passenger's, servos, cameras) must match. ``robot_map`` is the
    map file of a URDF ``robot``.

    Raises:
        ValueError: The robots differ (unless ``allow_mismatch``), or either cannot be loaded.
    """
    trained = trained_robot(policy)
    mine, theirs = load_robot(robot, robot_map), load_robot(trained, trained_robot_map(policy))
    if mine.fingerprint() != theirs.fingerprint() and not allow_mismatch:
        changed = differences(theirs, mine)
        shown = "; ".join(changed[:6]) + (f"; and {len(changed) - 6} more" if len(changed) > 6 else "")
        here = f"robot {mine.name!r}" if mine.name != theirs.name else f"a robot also named {mine.name!r}"
        raise ValueError(f"{spec!r} was trained on robot {theirs.name!r} (fingerprint {theirs.fingerprint()}), not on "
                         f"{here} (fingerprint {mine.fingerprint()}): {shown} (trained vs this); pass "
                         "--allow-robot-mismatch (allow_robot_mismatch=True) to run it anyway")


def controller_factory(spec: str, env_id: str = ENV_ID, robot=None, allow_robot_mismatch: bool = False,
                       robot_map=None):
    """(controller factory from a seed, env kwargs it needs) for a reference controller name,
    ``"pretrained"``, a run directory, a checkpoint file or an exported model directory (through the
    deploy runtime, :func:`~flipper_rl.control.deployed.deployed_factory`, on the robot's own sensors with
    ``+native``, :data:`~flipper_rl.control.deployed.NATIVE_SUFFIX`; any of them with ``+guard``: behind the
    tip-over guard, :data:`~flipper_rl.control.guarded.GUARD_SUFFIX`; with ``+edge``: behind the edge governor,
    :data:`~flipper_rl.control.edge_governed.EDGE_SUFFIX`, and ``+edge+guard`` behind both), checked against the
    env it will run in and, for a learned policy, against the ``robot`` (name, file or description; a URDF with
    its map file ``robot_map``; None = the robot it was trained on, which the returned env kwargs then name, with its
    map file if it has one, when it is not the default).

    Raises:
        FileNotFoundError, ValueError, RuntimeError: The policy cannot be loaded or cannot act in
            ``env_id`` (another observation or action space; a reference controller off the stairs;
            another robot than it was trained on, unless ``allow_robot_mismatch``).
    """
    from flipper_rl.control.deployed import NATIVE_SUFFIX, deployed_factory, is_exported
    from flipper_rl.control.edge_governed import edge_factory, split_edge
    from flipper_rl.control.guarded import guarded_factory, split_guard
    from flipper_rl.control.names import split_suffix
    from flipper_rl.control.reference import REFERENCE_CONTROLLERS, make_controller
    from flipper_rl.sim.sensors import RobotCameraSpec

    spec, guard = split_guard(spec)
    if guard is not None:  # the controller behind the tip-over guard (control/guarded.py)
        factory, needs = controller_factory(spec, env_id, robot, allow_robot_mismatch, robot_map)
        return guarded_factory(factory, guard), needs
    spec, edge = split_edge(spec)
    if edge is not None:  # the controller behind the edge governor (control/edge_governed.py)
        factory, needs = controller_factory(spec, env_id, robot, allow_robot_mismatch, robot_map)
        return edge_factory(factory, edge), needs
    spec, native = split_suffix(spec, NATIVE_SUFFIX)
    if is_exported(spec):  # an exported model: through the on-robot runtime (control/deployed.py)
        return deployed_factory(spec, robot, allow_robot_mismatch, robot_map, RobotCameraSpec() if native else None)
    if native:
        raise ValueError(f"{spec + NATIVE_SUFFIX!r}: {NATIVE_SUFFIX} runs an exported model (flipper-rl export) on "
                         f"the robot's own sensors; {spec!r} is not an exported model directory")
    if spec in REFERENCE_CONTROLLERS:
        if env_id not in FLIPPER_ENV_IDS:
            raise ValueError(f"the reference controller {spec!r} drives only {', '.join(FLIPPER_ENV_IDS)}, "
                             f"not {env_id}")
        return (lambda seed: make_controller(spec, seed)), {}
    import torch

    # Acting is one observation at a time: a second intra-op thread only adds sync cost, and
    # on a 2-core machine whose other core is busy it stalls each forward (0.07 -> 28 ms).
    torch.set_num_threads(1)
    controller = load_controller(spec)
    needs = dict(controller.env_kwargs)
    if robot is None and (own := own_robot_kwargs(controller.policy)):
        needs.update(own)  # no robot asked for: its own (a URDF robot's map file goes with it)
        robot, robot_map = own["robot"], own.get("robot_map")
    check_robot_for(controller.policy, spec, robot, allow_robot_mismatch, robot_map)
    robot_kwargs = {} if robot is None else {"robot": robot, **({} if robot_map is None else {"robot_map": robot_map})}
    check_env_for(controller.policy, env_id, {**needs, **robot_kwargs})
    return (lambda seed: controller), needs


def check_env_for(policy, env_id: str, env_kwargs: dict) -> None:
    """Refuse an env id that is not registered, or whose spaces the policy was not trained on.

    Raises:
        ValueError: Naming the env and what is wrong.
    """
    if env_id.startswith("flipper_rl/"):
        import flipper_rl  # noqa: F401  (registers the package's envs)
    if env_id not in gym.registry:
        raise ValueError(f"--env {env_id!r} is not a registered Gymnasium env")
    env = gym.make(env_id, **(env_kwargs if env_id.startswith("flipper_rl/") else {}))
    try:
        policy.check_spaces(env.observation_space, env.action_space, env_id)
    finally:
        env.close()


def export_policy(source: str | Path, destination: str | Path, extra: dict | None = None) -> Path:
    """Write only the policy (and its evaluation) of a run's checkpoint to ``destination``: this is
    how ``pretrained/climb.pt`` is made. ``extra`` entries are added (e.g. a model card)."""
    payload = load_checkpoint(find_checkpoint(Path(source)), require=("policy",))
    keep = {k: payload[k] for k in ("policy", "eval", "step", "wall_s") if k in payload}
    destination = Path(destination)
    destination.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(destination, {"kind": "policy", **keep, **(extra or {})})
    return destination
