"""Run directories made before the layout change (tests/data/pre_layout, commit 290fefe) still load
and resume: every agent's checkpoint loads into today's agent and saves back bit for bit, and the
resumed run reaches exactly what that commit's own resume reached (agent state and logged rows) on
the CPU model that made the fixtures."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch
from state_compare import assert_state_equal

from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.registry import algorithm
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.config import RunConfig
from flipper_rl.training.envs import make_env
from flipper_rl.training.run import train

FIXTURES = Path(__file__).resolve().parents[1] / "data" / "pre_layout"
CASES = sorted(p.name for p in FIXTURES.iterdir() if (p / "expected.json").exists())


def digest(x, h) -> None:
    """SHA-256 update over a checkpoint entry (the function that made ``expected.json``)."""
    if isinstance(x, torch.Tensor):
        h.update(str((x.dtype, tuple(x.shape))).encode())
        h.update(x.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes() if x.numel() else b"")
    elif isinstance(x, np.ndarray):
        h.update(str((x.dtype, x.shape)).encode())
        h.update(x.tobytes())
    elif isinstance(x, dict):
        for k in sorted(x, key=str):
            h.update(repr(k).encode())
            digest(x[k], h)
    elif isinstance(x, list | tuple):
        h.update(f"seq{len(x)}".encode())
        for v in x:
            digest(v, h)
    else:
        h.update(repr(x).encode())


def _cpu_model() -> str:
    """The CPU as the fixtures name it: lscpu's model name, with " avx512" where the CPU has AVX-512.

    "AMD EPYC" names several generations; the SAC-family fixtures' float results differ between those
    with AVX-512 and those without (measured 2026-12-24: rsac and sac_synth resume to other bits on an
    AVX-512 EPYC at the fixtures' own commit), so the instruction set is part of the name. The fixtures
    were made without it: on an AVX-512 machine the resume still runs and is checked, the bits are not.
    """
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return platform.processor()
    name = next((line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name")), "")
    flags = next((line.split(":", 1)[1].split() for line in out.splitlines() if line.startswith("Flags")), [])
    return name + (" avx512" if "avx512f" in flags else "")


def test_there_is_a_fixture_per_algorithm():
    algos = {json.loads((FIXTURES / c / "expected.json").read_text())["algo"] for c in CASES}
    assert algos == {"ddpg", "td3", "sac", "naf", "dqn", "rsac"}


@pytest.mark.parametrize("case", CASES)
def test_an_old_checkpoint_loads_into_todays_agent_and_saves_back_bit_for_bit(case):
    run = FIXTURES / case
    cfg = RunConfig.from_json(json.loads((run / "config.json").read_text()))
    ckpt = load_checkpoint(run / "last.pt", require=("agent", "policy"))
    _, agent_cls = algorithm(cfg.algo)
    env = make_env(cfg.env)
    try:
        spec = ObsSpec.from_space(env.observation_space)
        agent = agent_cls(cfg.agent, spec, env.action_space, np.random.SeedSequence(123), cfg.env.env_id)
    finally:
        env.close()
    agent.load_state_dict(ckpt["agent"])
    assert_state_equal(agent.state_dict(), ckpt["agent"], "agent")


@pytest.mark.parametrize("case", CASES)
def test_an_old_run_resumes_as_it_did_before_the_move(case, tmp_path):
    expected = json.loads((FIXTURES / case / "expected.json").read_text())
    run = tmp_path / case
    shutil.copytree(FIXTURES / case, run, ignore=shutil.ignore_patterns("expected.json"))
    cfg = RunConfig.from_json(json.loads((run / "config.json").read_text()))
    cfg = dataclasses.replace(cfg, loop=dataclasses.replace(cfg.loop, total_steps=expected["resume_to"]))
    summary = train(cfg, run, resume=True, progress=False)
    ckpt = load_checkpoint(run / "last.pt", require=("agent",))
    assert {k: ckpt["run"][k] for k in expected["run"]} == expected["run"] and summary["steps"] == expected["resume_to"]
    rows = [",".join(r.split(",")[:3]) for r in (run / "metrics.csv").read_text().splitlines()[1:] if ",perf/" not in r]
    h = hashlib.sha256()
    digest(ckpt["agent"], h)
    if _cpu_model() != expected["cpu"] or torch.__version__.split("+")[0] != expected["torch"]:
        pytest.skip(f"bit-exact figures are of {expected['cpu']} / torch {expected['torch']}; this is "
                    f"{_cpu_model()} / torch {torch.__version__} (the resume itself ran and reached the step count)")
    assert hashlib.sha256("\n".join(rows).encode()).hexdigest() == expected["rows_sha256"], "logged rows differ"
    assert h.hexdigest() == expected["agent_sha256"], "the resumed agent differs from the pre-move resume's"
