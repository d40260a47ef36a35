"""scripts/cell-readme.py: a run folder's failures by kind are quoted with the command that sorted them."""

import importlib.util
import json
import shutil


def load(root):
    spec = importlib.util.spec_from_file_location("cell_readme", root / "scripts" / "cell-readme.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_flat_seeds_failures_name_the_flat_agent_and_its_counts(root, tmp_path, monkeypatch):
    seed = root / "results" / "flat-paper" / "rooms"
    out = tmp_path / "rooms"
    (out / "failures").mkdir(parents=True)
    for name in ["config.toml", "stops.json", "curve.txt"]:
        shutil.copy(seed / name, out / name)
    counts = {"collision_no_goals": 7, "timeout_stuck": 2}
    (out / "failures" / "failures.json").write_text(json.dumps({"trials": 20, "failed": 9, "counts": counts}))
    monkeypatch.chdir(root)
    readme = load(root).main(out, "configs/rooms-flat-paper.toml", "flat-paper:rooms:5 5 5", "")
    assert "`hrlnav eval --agent flat --run RUN --trials 200 --seed 2000000 --failures failures`" in readme
    assert "9 of 20 failed: collision: 7; time-out, stuck: 2." in readme
    assert "--agent hrl" not in readme


def test_a_folder_without_failures_has_no_failures_section(root, tmp_path, monkeypatch):
    seed = root / "results" / "flat-paper" / "rooms"
    out = tmp_path / "rooms"
    out.mkdir()
    for name in ["config.toml", "stops.json", "curve.txt"]:
        shutil.copy(seed / name, out / name)
    monkeypatch.chdir(root)
    readme = load(root).main(out, "configs/rooms-flat-paper.toml", "flat-paper:rooms:5 5 5", "")
    assert "## Failures by kind" not in readme
    assert "## Free choices" in readme
