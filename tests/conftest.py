import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")


import numpy as np  # noqa: E402
import pytest  # noqa: E402

SMALL_NET = dict(conv_filters=(4, 8), vector_dim=16, hidden=(32, 32))
"""A network small enough to export and run in a test."""
SMALL_KINDS = ("actor-2d", "actor-3d", "q", "recurrent")


def small_policy(kind: str):
    """An untrained policy of ``kind`` (actor-2d, actor-3d, q, recurrent) on the stairs env with proprioception."""
    import gymnasium as gym
    import torch

    import flipper_rl
    from flipper_rl.agents.net_config import NetConfig
    from flipper_rl.agents.networks import build_actor
    from flipper_rl.agents.obs import ObsSpec
    from flipper_rl.agents.policies.actor import Policy
    from flipper_rl.agents.policies.discrete import DiscretePolicy, build_q_network
    from flipper_rl.agents.policies.recurrent import RecurrentActor, RecurrentPolicy, step_spec

    env_kwargs = {"proprioception": True}
    env = gym.make(flipper_rl.ENV_ID, **env_kwargs)
    spec = ObsSpec.from_space(env.observation_space)
    env.close()
    torch.manual_seed(0)
    low, high = -np.ones(2), np.ones(2)
    if kind in ("actor-2d", "actor-3d"):
        cfg = NetConfig(net=kind[-2:], **SMALL_NET)
        return Policy(build_actor(spec, 2, cfg).eval(), spec, low, high, cfg, "td3", flipper_rl.ENV_ID, env_kwargs)
    cfg = NetConfig(**SMALL_NET)
    if kind == "q":
        return DiscretePolicy(build_q_network(spec, 9, cfg).eval(), spec, cfg, "dqn", flipper_rl.DISCRETE_ENV_ID,
                              env_kwargs)
    actor = RecurrentActor(step_spec(spec), 2, cfg, lstm_hidden=16).eval()
    return RecurrentPolicy(actor, spec, low, high, cfg, "rsac", flipper_rl.ENV_ID, env_kwargs)


def small_lever_policy():
    """An untrained actor of ``flipper_rl/PassengerChair-v0`` (flippers, seat and belt speed: 4 components)
    whose run stored only what it changed (the terrain), as a run of that id does: the robot, the levers and
    the proprioception come from the id's registration."""
    import gymnasium as gym
    import torch

    import flipper_rl  # noqa: F401  (registers the ids)
    from flipper_rl.agents.net_config import NetConfig
    from flipper_rl.agents.networks import build_actor
    from flipper_rl.agents.obs import ObsSpec
    from flipper_rl.agents.policies.actor import Policy

    env_id = "flipper_rl/PassengerChair-v0"
    env = gym.make(env_id)
    spec, n = ObsSpec.from_space(env.observation_space), env.action_space.shape[0]
    env.close()
    torch.manual_seed(0)
    cfg = NetConfig(net="2d", **SMALL_NET)
    return Policy(build_actor(spec, n, cfg).eval(), spec, -np.ones(n), np.ones(n), cfg, "td3-lag", env_id,
                  {"terrain": "carry-train"})


@pytest.fixture(scope="session")
def exported_levers(tmp_path_factory):
    """:func:`small_lever_policy` saved and exported: (policy, model dir, contract)."""
    from flipper_rl.agents.policies.actor import load_policy
    from flipper_rl.export import export_policy_dir
    from flipper_rl.storage import save_checkpoint

    root = tmp_path_factory.mktemp("levers")
    save_checkpoint(root / "policy.pt", {"kind": "policy", "policy": small_lever_policy().to_payload()})
    contract = export_policy_dir(str(root / "policy.pt"), root / "model")
    return load_policy(root / "policy.pt"), root / "model", contract


@pytest.fixture(scope="session")
def exported_small(tmp_path_factory):
    """Each kind's small policy saved as a checkpoint and exported: {kind: (policy, model dir, contract)}."""
    from flipper_rl.agents.policies.actor import load_policy
    from flipper_rl.export import export_policy_dir
    from flipper_rl.storage import save_checkpoint

    out = {}
    for kind in SMALL_KINDS:
        policy = small_policy(kind)
        root = tmp_path_factory.mktemp(kind)
        save_checkpoint(root / "policy.pt", {"kind": "policy", "policy": policy.to_payload()})
        contract = export_policy_dir(str(root / "policy.pt"), root / "model")
        out[kind] = (load_policy(root / "policy.pt"), root / "model", contract)
    return out


def _tumbling_box(cone: str, condim: int):
    """A box thrown tumbling onto a plane and a step (contacts made, lost, sliding), every 10th state."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(f"""
<mujoco><option timestep="0.002" cone="{cone}"/><worldbody>
  <geom type="plane" size="3 3 0.1" condim="{condim}"/><geom type="box" pos="0.4 0 0.05" size="0.2 1 0.05"/>
  <body name="chassis" pos="0 0 0.4" euler="10 20 5"><freejoint/>
    <geom type="box" size="0.1 0.2 0.3" mass="10" condim="{condim}"/>
    <geom type="sphere" size="0.05" pos="0.1 0.2 -0.3"/>
  </body>
</worldbody></mujoco>""")
    data = mujoco.MjData(model)
    data.qvel[:6] = [1.0, 0.3, 0.0, 2.0, -3.0, 1.0]
    states = []
    for _ in range(150):
        mujoco.mj_step(model, data, nstep=10)
        states.append(mujoco.MjData(model))
        mujoco.mj_copyData(states[-1], model, data)
    return model, states


@pytest.fixture
def tumbling_box():
    """``tumbling_box(cone, condim)``: (model, every 10th state) of a box thrown onto a plane and a step,
    the contact sets the stability meter's and the step's contact tests run on."""
    return _tumbling_box


def _edge_frame(camera, edge_m: float | None, drop_m: float = 0.17, pitch_rad: float = 0.0) -> np.ndarray:
    """The z-depth image of level floor that ends ``edge_m`` ahead of the chassis centre in a drop of ``drop_m``
    (None: floor everywhere), by intersecting each pixel's ray with the floor (a step down's riser faces away)."""
    a = math.radians(camera.tilt_down_deg) - pitch_rad
    up = np.tan(math.radians(camera.vfov_deg) / 2) * (1 - 2 * (np.arange(camera.height_px) + 0.5) / camera.height_px)
    falls = math.sin(a) - up * math.cos(a)  # height lost per metre of z-depth
    ahead = math.cos(a) + up * math.sin(a)  # forward per metre of z-depth
    with np.errstate(divide="ignore"):
        z = np.where(falls > 0, camera.height_m / falls, np.inf)
        if edge_m is not None:
            past = z * ahead + camera.forward_m > edge_m
            z = np.where(past & (falls > 0), (camera.height_m + drop_m) / falls, z)
    z = np.where(z <= 4.5, z, 0.0)
    return np.repeat(z[:, None], camera.width_px, axis=1)


@pytest.fixture(scope="session")
def edge_frame():
    """The z-depth frame of a drop ahead for a camera (tests of the edge governor): :func:`_edge_frame`."""
    return _edge_frame
