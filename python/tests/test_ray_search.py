"""examples/ray_search.py: a 2-trial search of tiny `hrlnav train` runs, judged on validation
trials, on a local Ray."""

import csv
import json
import subprocess
import sys

TINY = """agent = "flat"
[td3]
hidden = [16, 16]
batch_size = 16
[collect]
learning_starts = 100
buffer_size = 2000
[train]
envs = 4
log_every = 400
checkpoint_every = 400
"""


def test_a_two_trial_search_judges_every_rung_on_validation_seeds(root, tmp_path, hrlnav_bin):
    base = tmp_path / "base.toml"
    base.write_text(TINY)
    space = tmp_path / "space.json"
    space.write_text(json.dumps({"td3.learning_rate": [1e-3, 3e-4], "flat.act_reward": {"uniform": [0.0, 0.02]}}))
    cmd = [sys.executable, str(root / "examples" / "ray_search.py"), "--num-cpus", "2", "--base", str(base), "--space", str(space)]
    cmd += ["--samples", "2", "--rungs", "2", "--rung-minutes", "0.02", "--val-trials", "4", "--grace", "2", "--out", str(tmp_path / "out"), "--hrlnav", hrlnav_bin]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    with open(tmp_path / "out" / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    for row in rows:
        assert 0.0 <= float(row["val_success"]) <= 1.0
        assert row["td3.learning_rate"] in ("0.001", "0.0003")
        assert 0.0 <= float(row["flat.act_reward"]) <= 0.02
    # A grace of two rungs: ASHA stops no trial before its second rung, here the last.
    assert [int(r["rungs"]) for r in rows] == [2, 2]
    trials = list((tmp_path / "out" / "trials").iterdir())
    for trial in trials:
        rungs = [json.loads(line) for line in (trial / "rungs.jsonl").read_text().splitlines()]
        assert [r["rung"] for r in rungs] == list(range(1, len(rungs) + 1))
        assert all(r["steps"] > 0 for r in rungs), "each rung trains on"
        assert "learning_rate = " in (trial / "sweep.toml").read_text()
        assert not (trial / "run" / "checkpoint.bpk").exists(), "a trial that ran every rung keeps its record, not its replay"
    # The tables are the trial folders' own: rewriting them gives the same.
    before = (tmp_path / "out" / "results.md").read_text()
    again = subprocess.run(cmd + ["--summarize"], capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr[-3000:]
    assert (tmp_path / "out" / "results.md").read_text() == before
