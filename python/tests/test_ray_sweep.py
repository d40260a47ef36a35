"""examples/ray_sweep.py: a 2-trial sweep of tiny `hrlnav train` runs on a local Ray."""

import csv
import json
import subprocess
import sys

TINY = {
    "agent": "flat",
    "td3": {"hidden": [16, 16], "learning_starts": 100, "batch_size": 16, "buffer_size": 2000},
    "train": {"envs": 4, "log_every": 400, "checkpoint_every": 800},
}


def test_a_two_trial_sweep_reports_every_trial_and_writes_one_table(root, tmp_path, hrlnav_bin):
    cmd = [sys.executable, str(root / "examples" / "ray_sweep.py"), "--num-cpus", "2", "--seeds", "0", "1", "--worlds", "rooms"]
    cmd += ["--param", "td3.learning_rate", "--values", "0.001", "--steps", "800", "--minutes", "2", "--base", json.dumps(TINY), "--out", str(tmp_path), "--hrlnav", hrlnav_bin]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    with open(tmp_path / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["seed"] for r in rows) == ["0", "1"]
    assert all(float(r["step"]) == 800 and r["world"] == "rooms" for r in rows)
    for seed in (0, 1):
        run = tmp_path / f"rooms-seed{seed}-td3.learning_rate=0.001" / "run"
        assert "learning_rate = 0.001" in (run / "config.toml").read_text()
        assert len((run / "metrics.csv").read_text().splitlines()) == 3, "a header and a row per 400 steps"
    assert (tmp_path / "results.md").read_text().count("| rooms |") == 2
