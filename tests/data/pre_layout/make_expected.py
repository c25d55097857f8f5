"""With the pre-move code: resume each fixture's split run to N and record the digest (what a resume did before the move)."""
import json, shutil, sys, hashlib, dataclasses, pathlib, tempfile
sys.path.insert(0, "/tmp/old/tests/agents")
import conftest  # noqa
from flipper_rl.training.config import RunConfig
from flipper_rl.training.run import train
from flipper_rl.storage import load_checkpoint
sys.path.insert(0, "/tmp")
exec(open("/work/main/tests/agents/test_pre_layout_runs.py").read().split("def _cpu_model")[0].split("FIXTURES =")[0].split("from flipper_rl")[0])
src = open("/work/main/tests/agents/test_pre_layout_runs.py").read()
ns = {}
exec("import numpy as np\nimport torch\n" + src[src.index("def digest"):src.index("def _cpu_model")], ns)
digest = ns["digest"]
FIX = pathlib.Path("/work/main/tests/data/pre_layout")
for case in sorted(p.name for p in FIX.iterdir() if (p / "expected.json").exists()):
    exp = json.loads((FIX / case / "expected.json").read_text())
    run = pathlib.Path(tempfile.mkdtemp()) / case
    shutil.copytree(FIX / case, run, ignore=shutil.ignore_patterns("expected.json"))
    cfg = RunConfig.from_json(json.loads((run / "config.json").read_text()))
    cfg = dataclasses.replace(cfg, loop=dataclasses.replace(cfg.loop, total_steps=exp["resume_to"]))
    train(cfg, run, resume=True, progress=False)
    ck = load_checkpoint(run / "last.pt", require=("agent",))
    h = hashlib.sha256(); digest(ck["agent"], h)
    rows = [",".join(r.split(",")[:3]) for r in (run / "metrics.csv").read_text().splitlines()[1:] if ",perf/" not in r]
    exp.update({"agent_sha256": h.hexdigest(), "rows_sha256": hashlib.sha256("\n".join(rows).encode()).hexdigest(),
                "run": {k: ck["run"][k] for k in ("step", "episode", "updates")},
                "made_by": "commit 290fefe resuming this folder's run to resume_to"})
    (FIX / case / "expected.json").write_text(json.dumps(exp, indent=1))
    print(case, exp["run"], flush=True)
