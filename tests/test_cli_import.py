"""Start-up: the command line imports no heavy module (each command imports what it runs), and the
package's envs are registered however Gymnasium and the package are imported."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "mujoco", "ray", "matplotlib", "stable_baselines3", "flipper_rl.envs.flipper",
         "gymnasium", "numpy")
"""What ``flipper-rl --help`` must not import (Gymnasium and NumPy: half its start-up)."""


def _run(code: str) -> str:
    """The last line ``code`` prints in a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return out.strip().splitlines()[-1]


def _loaded_after(statement: str) -> list[str]:
    """Which of HEAVY a fresh interpreter holds after ``statement``."""
    return json.loads(_run(f"import json, sys\n{statement}\n"
                           f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"))


def test_importing_the_cli_imports_no_heavy_module():
    assert _loaded_after("import flipper_rl.cli.app") == []


def test_help_of_every_command_imports_no_heavy_module():
    statement = ("from typer.testing import CliRunner\nfrom flipper_rl.cli.app import app\n"
                 "for cmd in ([], ['train'], ['eval'], ['video'], ['terrains'], ['plot'], ['curves'], ['sweep'],\n"
                 "            ['report'], ['bench', 'env'], ['bench', 'update']):\n"
                 "    result = CliRunner().invoke(app, [*cmd, '--help'])\n"
                 "    assert result.exit_code == 0 and '--help' in result.output, (cmd, result.output)")
    assert _loaded_after(statement) == []


@pytest.mark.parametrize("imports", [
    "import flipper_rl\nimport gymnasium as gym",  # the registration waits for Gymnasium
    "import gymnasium as gym\nimport flipper_rl",  # Gymnasium first: at once
    "import flipper_rl\nfrom gymnasium.envs.registration import registry\nimport gymnasium as gym",
])
def test_the_envs_are_registered_whichever_is_imported_first(imports):
    code = (f"{imports}\nids = (flipper_rl.ENV_ID, flipper_rl.TERRAIN_ENV_ID, flipper_rl.DISCRETE_ENV_ID)\n"
            "specs = [gym.spec(i) for i in ids]\n"
            "print([s.max_episode_steps for s in specs], specs[1].kwargs, gym.make(ids[0]).spec.id)")
    assert _run(code) == "[150, 400, 150] {'terrain': 'mixed'} flipper_rl/FlipperStairs-v0"
