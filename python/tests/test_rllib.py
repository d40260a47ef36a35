"""examples/rllib_ppo.py: RLlib builds hrlnav.VectorEnv as Gymnasium's vector entry point and trains."""

import json
import subprocess
import sys


def test_rllib_ppo_runs_an_iteration_on_the_vector_env(root):
    cmd = [sys.executable, str(root / "examples" / "rllib_ppo.py"), "--iterations", "1", "--envs", "2", "--batch", "64"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    assert rows and rows[-1]["iteration"] == 1 and rows[-1]["env_steps"] >= 64
