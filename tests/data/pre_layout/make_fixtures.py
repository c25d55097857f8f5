"""Pre-move fixtures: for each algorithm a run stopped at step M (to resume) and the straight run to N."""
import json, shutil, sys, hashlib
sys.path.insert(0, "/tmp/old/tests/agents")
import conftest  # registers FlipperSynthetic-v0
import gymnasium as gym
import numpy as np, torch
from flipper_rl.training.config import make_config
from flipper_rl.training.run import train
from flipper_rl.storage import load_checkpoint

OUT = __import__("pathlib").Path(sys.argv[1])
SYN = "FlipperSynthetic-v0"
base_p = dict(env_id="Pendulum-v1", learning_starts=100, eval_every=200, eval_episodes=1, checkpoint_every=200,
              log_every=100, hidden=(32, 32), vector_dim=16, buffer_size=1000, torch_threads=1)
base_s = dict(env_id=SYN, learning_starts=40, batch_size=8, eval_every=60, eval_episodes=1, checkpoint_every=40,
              log_every=20, conv_filters=(4, 8), hidden=(32,), vector_dim=8, buffer_size=300, torch_threads=1)
CASES = {
    "ddpg": ("ddpg", dict(base_p), 200, 400),
    "td3": ("td3", dict(base_p), 200, 400),
    "sac": ("sac", dict(base_p), 200, 400),
    "naf": ("naf", dict(base_p), 200, 400),
    "dqn": ("dqn", dict(base_p, env_id="CartPole-v1", updates_per_step=1.0), 200, 400),
    "sac_synth": ("sac", dict(base_s, env_kwargs={"episode_len": 30, "size": 16, "privileged": True},
                              n_step=3, asymmetric_critic=True, augment_shift_px=2, critic_depth=False), 80, 160),
    "ddpg_synth": ("ddpg", dict(base_s, env_kwargs={"episode_len": 30, "size": 16, "terminate_prob": 0.02}, n_step=2), 80, 160),
    "td3_synth": ("td3", dict(base_s, env_kwargs={"episode_len": 30, "size": 16}, augment_shift_px=1), 80, 160),
    "rsac": ("rsac", dict(base_s, env_kwargs={"episode_len": 20, "size": 16, "proprio": True, "privileged": True},
                          batch_size=4, burn_in=2, train_len=4, lstm_hidden=8), 80, 160),
}

def digest(x, h):
    if isinstance(x, torch.Tensor):
        h.update(str((x.dtype, tuple(x.shape))).encode()); h.update(x.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes() if x.numel() else b"")
    elif isinstance(x, np.ndarray):
        h.update(str((x.dtype, x.shape)).encode()); h.update(x.tobytes())
    elif isinstance(x, dict):
        for k in sorted(x, key=str):
            h.update(repr(k).encode()); digest(x[k], h)
    elif isinstance(x, (list, tuple)):
        h.update(f"seq{len(x)}".encode())
        for v in x: digest(v, h)
    else:
        h.update(repr(x).encode())

for name, (algo, ov, m, n) in CASES.items():
    straight, split = OUT / name / "straight", OUT / name / "split"
    shutil.rmtree(OUT / name, ignore_errors=True)
    train(make_config(algo=algo, overrides=dict(ov, total_steps=n)), straight, progress=False)
    train(make_config(algo=algo, overrides=dict(ov, total_steps=m)), split, progress=False)
    ck = load_checkpoint(straight / "last.pt", require=("agent",))
    h = hashlib.sha256(); digest(ck["agent"], h)
    rows = [r for r in (straight / "metrics.csv").read_text().splitlines()[1:] if ",perf/" not in r]
    rows = [",".join(r.split(",")[:3]) for r in rows]
    (OUT / name / "expected.json").write_text(json.dumps({"algo": algo, "resume_to": n, "agent_sha256": h.hexdigest(),
        "run": {k: ck["run"][k] for k in ("step", "episode", "updates")}, "rows_sha256": hashlib.sha256("\n".join(rows).encode()).hexdigest()}, indent=1))
    print(name, "done", flush=True)
