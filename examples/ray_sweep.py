"""A grid of `hrlnav train` runs as Ray Tune trials: seeds x worlds x one config value.

    python examples/ray_sweep.py --seeds 0 1 --worlds rooms mazes \
        --param td3.learning_rate --values 3e-4 1e-3 --minutes 10 --out runs/sweep

Each trial writes a config (``--base`` with its world, seed and value), runs
``hrlnav train --config ... --out TRIAL_DIR --minutes M`` (``--steps`` caps it too), reports
every row of the run's ``metrics.csv`` to Tune as it appears, and the sweep writes one table
of every trial's last row to ``OUT/results.md`` and ``OUT/results.csv``.

On a laptop it starts a local Ray (``--num-cpus``, one CPU and one thread per trial). On a
cluster, start Ray there (``ray start --head`` and ``ray start --address=HEAD:6379`` on each
node), then pass ``--address auto`` (or ``ray://HEAD:10001``): trials spread over the nodes
unchanged. Each node needs the repository at the same path, built (``cargo build --release``),
and ``--out`` on a shared filesystem.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import pathlib
import subprocess
import time
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
# The CLI `cargo build --release` made (HRLNAV_BIN, or under CARGO_TARGET_DIR when it is set).
HRLNAV_BIN = os.environ.get("HRLNAV_BIN") or str(pathlib.Path(os.environ.get("CARGO_TARGET_DIR") or ROOT / "target") / "release" / "hrlnav")


def nested(dotted: str, value: Any) -> dict:
    """``"td3.learning_rate", 1e-3`` → ``{"td3": {"learning_rate": 1e-3}}``."""
    out: dict = {}
    node = out
    *parents, last = dotted.split(".")
    for p in parents:
        node = node.setdefault(p, {})
    node[last] = value
    return out


def merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def read_rows(path: pathlib.Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return [{k: float(v) if v not in ("", None) else float("nan") for k, v in row.items()} for row in csv.DictReader(f)]


def trial(config: dict) -> None:
    """One Tune trial: one `hrlnav train` run, its metrics reported row by row."""
    from ray import tune

    from hrlnav.config import config_text

    out = pathlib.Path(config["out"]) / f"{config['world']}-seed{config['seed']}-{config['param']}={config['value']}"
    out.mkdir(parents=True, exist_ok=True)
    base = json.loads(config["base"])
    cfg = merge(merge(base, {"world": {"kind": config["world"]}}), nested(config["param"], config["value"]))
    text, _ = config_text(cfg)
    (out / "sweep.toml").write_text(text)
    run = out / "run"
    cmd = [config["hrlnav"], "train", "--threads", "1", "--minutes", str(config["minutes"]), "--seed", str(config["seed"])]
    cmd += ["--resume", str(run)] if (run / "checkpoint.bpk").exists() else ["--config", str(out / "sweep.toml"), "--out", str(run)]
    if config.get("steps"):
        cmd += ["--steps", str(config["steps"])]
    with open(out / "train.log", "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        reported = 0

        def report_new() -> None:
            nonlocal reported
            rows = read_rows(run / "metrics.csv")
            for row in rows[reported:]:
                tune.report({**row, "world": config["world"], "seed": config["seed"], "value": config["value"]})
            reported = len(rows)

        while proc.poll() is None:
            time.sleep(2)
            report_new()
        report_new()
    if proc.returncode != 0:
        raise RuntimeError(f"hrlnav train failed ({proc.returncode}); see {out / 'train.log'}")
    if reported == 0:
        raise RuntimeError(f"hrlnav train wrote no metrics row; see {out / 'train.log'}")


def write_table(results, out: pathlib.Path, param: str) -> None:
    cols = ["world", "seed", "value", "step", "episodes", "success_rate", "mean_return", "wall_s"]
    rows = [[r.metrics.get(c) for c in cols] for r in results if r.metrics]
    rows.sort(key=lambda r: (str(r[0]), str(r[2]), r[1]))
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        w.writerows(rows)
    fmt = lambda v: f"{v:.3f}" if isinstance(v, float) else str(v)
    lines = [f"| world | seed | {param} | env steps | episodes | success | return | wall s |", "|" + " --- |" * len(cols)]
    lines += ["| " + " | ".join(fmt(v) for v in r) + " |" for r in rows]
    (out / "results.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--worlds", nargs="+", default=["rooms"])
    p.add_argument("--param", default="td3.learning_rate", help="a config field, dotted")
    p.add_argument("--values", type=float, nargs="+", default=[3e-4])
    p.add_argument("--base", default=json.dumps({"agent": "flat", "train": {"envs": 16, "log_every": 5000}}), help="the runs' config, as JSON")
    p.add_argument("--minutes", type=float, default=10)
    p.add_argument("--steps", type=int, help="also stop each run here")
    p.add_argument("--out", default="runs/sweep")
    p.add_argument("--address", help="a running Ray cluster (auto, or ray://HEAD:10001); a local Ray without")
    p.add_argument("--num-cpus", type=int, default=os.cpu_count())
    p.add_argument("--hrlnav", default=HRLNAV_BIN)
    args = p.parse_args()

    import ray
    from ray import tune

    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False)
    out = pathlib.Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    space = {
        "seed": tune.grid_search(args.seeds),
        "world": tune.grid_search(args.worlds),
        "value": tune.grid_search(args.values),
        "param": args.param,
        "base": args.base,
        "minutes": args.minutes,
        "steps": args.steps,
        "out": str(out),
        "hrlnav": str(pathlib.Path(args.hrlnav).resolve()),
    }
    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": 1}),
        param_space=space,
        run_config=tune.RunConfig(name="hrlnav-sweep", storage_path=str(out / "tune"), verbose=0),
    )
    results = tuner.fit()
    errors = [r.error for r in results if r.error]
    write_table(results, out, args.param)
    print((out / "results.md").read_text())
    ray.shutdown()
    if errors:
        raise SystemExit(f"{len(errors)} trial(s) failed: {errors[0]}")


if __name__ == "__main__":
    main()
