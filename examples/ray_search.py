"""A search over a run config's free choices with Ray Tune, judged on validation seeds, with
early stopping (ASHA, successive halving):

    python examples/ray_search.py --base configs/rooms-hrl-paper.toml \
        --space examples/spaces/hrl-paper.json --samples 24 --rung-minutes 3 --rungs 3 \
        --out runs/search-rooms

Each trial writes the base config with its sampled values (``sweep.toml``), then trains in
rungs of ``--rung-minutes`` (``hrlnav train --threads 1 --minutes M``, resumed from its
checkpoint for the next rung), or of ``--rung-steps`` env steps (``--steps``: equal experience
for every trial whatever the machine's load) and after each rung evaluates ``--val-trials`` validation trials
(``hrlnav eval --seed 2000000``: seeds 2000000 + i, never the table's 1000000…1000999) and
reports their success to Tune; ASHA stops the trials in the bottom half of each rung
(``--reduction``) from rung ``--grace`` on: a value that starts slowly, as a tighter collision
penalty may, gets that many rungs before it is compared. The space is a JSON object of dotted config fields, each a list (a choice
among its values) or ``{"loguniform": [lo, hi]}`` / ``{"uniform": [lo, hi]}``. The search
writes every trial's rungs to ``OUT/trials.csv``, a table of them ranked by their last
validation success to ``OUT/results.md`` (``--summarize`` rewrites them from the trial folders,
as after a search stopped with Ctrl-C), and the space to ``OUT/space.json``. A trial that ran
every rung deletes its checkpoint; the ones ASHA stopped keep theirs (replay included, 100+ MB
each), so that a trial can be carried on by hand: delete them when done.

One CPU and one training thread per trial; ``--num-cpus`` trials run at a time.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import os
import pathlib
import subprocess
import sys
import tomllib

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from ray_sweep import HRLNAV_BIN, ROOT, merge, nested  # noqa: E402

# The project's config writer, read from its file so that the search needs no built package.
_spec = importlib.util.spec_from_file_location("hrlnav_config", ROOT / "python" / "hrlnav" / "config.py")
_config = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_config)

VALIDATION_SEED = 2_000_000


def sample_space(space: dict) -> dict:
    """The JSON space as Tune's search space."""
    from ray import tune

    out = {}
    for field, spec in space.items():
        if isinstance(spec, list):
            out[field] = tune.choice(spec)
        elif "loguniform" in spec:
            out[field] = tune.loguniform(*spec["loguniform"])
        elif "uniform" in spec:
            out[field] = tune.uniform(*spec["uniform"])
        else:
            raise SystemExit(f"space field {field!r}: a list of values, or {{'uniform'|'loguniform': [lo, hi]}}, not {spec!r}")
    return out


def trial_config(base: dict, values: dict) -> dict:
    cfg = base
    for field, value in values.items():
        cfg = merge(cfg, nested(field, value))
    return cfg


def run(cmd: list[str], log: pathlib.Path, capture: bool = False) -> subprocess.CompletedProcess:
    """``cmd`` on one thread, its output appended to ``log`` (its stdout returned with ``capture``)."""
    with open(log, "a") as f:
        f.write("$ " + " ".join(cmd) + "\n")
        f.flush()
        # One thread per trial, evaluation included (it has no --threads).
        env = {**os.environ, "RAYON_NUM_THREADS": "1"}
        return subprocess.run(cmd, stdout=subprocess.PIPE if capture else f, stderr=f, text=True, check=False, env=env)


def trial(config: dict) -> None:
    """One Tune trial: `hrlnav train` in rungs, each judged on validation trials."""
    from ray import tune

    values = config["values"]
    out = pathlib.Path(config["out"]) / "trials" / f"{tune.get_context().get_trial_id()}"
    out.mkdir(parents=True, exist_ok=True)
    (out / "values.json").write_text(json.dumps(values, indent=1) + "\n")
    (out / "sweep.toml").write_text(_config._dict_to_toml(trial_config(json.loads(config["base"]), values)))
    rundir, log, hrlnav = out / "run", out / "train.log", config["hrlnav"]
    agent = json.loads(config["base"]).get("agent", "flat")
    for rung in range(1, config["rungs"] + 1):
        # A rung is env steps (the run's total after it) where given: trials then compare at
        # equal experience whatever the machine's load; else wall minutes of training.
        cmd = [hrlnav, "train", "--threads", "1"]
        cmd += ["--steps", str(rung * config["rung_steps"])] if config["rung_steps"] else ["--minutes", str(config["rung_minutes"])]
        cmd += ["--resume", str(rundir)] if (rundir / "checkpoint.bpk").exists() else ["--config", str(out / "sweep.toml"), "--out", str(rundir)]
        if run(cmd, log).returncode != 0:
            raise RuntimeError(f"hrlnav train failed; see {log}")
        ev = [hrlnav, "eval", "--agent", agent, "--run", str(rundir), "--trials", str(config["val_trials"]), "--seed", str(VALIDATION_SEED), "--json"]
        done = run(ev, log, capture=True)
        if done.returncode != 0:
            raise RuntimeError(f"hrlnav eval failed; see {log}")
        e = json.loads(done.stdout)
        stop = json.loads((rundir / "stops.json").read_text())[-1]
        row = {"rung": rung, "val_success": e["success"], "val_spl": e["spl"], "val_collision": e["collision"], "steps": stop["step"], "wall_s": stop["wall_s"]}
        with open(out / "rungs.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")
        if rung == config["rungs"]:
            # A trial that ran every rung keeps its checkpoint for nothing: the search keeps its
            # record. Before the report: Tune may end the trial inside its last one.
            (rundir / "checkpoint.bpk").unlink(missing_ok=True)
        tune.report(row)


def write_results(out: pathlib.Path, fields: list[str]) -> None:
    """The table of every trial's last rung, from the trial folders themselves (so that a
    search stopped early, or by Ctrl-C, still gets one: `--summarize` rewrites it)."""
    rows = []
    for trial in sorted((out / "trials").glob("*/values.json")):
        values = json.loads(trial.read_text())
        rungs = [json.loads(line) for line in (trial.parent / "rungs.jsonl").read_text().splitlines()] if (trial.parent / "rungs.jsonl").exists() else []
        if not rungs:
            continue
        last = rungs[-1]
        rows.append([last["rung"], last["val_success"], last["val_spl"], last["val_collision"], last["steps"], last["wall_s"]] + [values.get(f) for f in fields] + [trial.parent.name])
    rows.sort(key=lambda row: (-row[0], -row[1]))
    head = ["rungs", "val_success", "val_spl", "val_collision", "steps", "wall_s"] + fields + ["trial"]
    with open(out / "trials.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        w.writerows(rows)
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    (out / "results.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", required=True, help="the run config the trials vary (TOML)")
    p.add_argument("--space", required=True, help="JSON: dotted field -> list of values, or {uniform|loguniform: [lo, hi]}")
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--rung-minutes", type=float, default=3)
    p.add_argument("--rung-steps", type=int, help="a rung as env steps instead of minutes")
    p.add_argument("--rungs", type=int, default=3, help="the most rungs a trial trains")
    p.add_argument("--reduction", type=float, default=2, help="ASHA keeps 1 / reduction of each rung")
    p.add_argument("--grace", type=int, default=1, help="the rungs every trial trains before ASHA may stop it")
    p.add_argument("--val-trials", type=int, default=200)
    p.add_argument("--seed", type=int, default=0, help="the search's sampler seed")
    p.add_argument("--out", default="runs/search")
    p.add_argument("--num-cpus", type=int, default=os.cpu_count())
    p.add_argument("--hrlnav", default=HRLNAV_BIN)
    p.add_argument("--summarize", action="store_true", help="only rewrite OUT's tables from its trial folders")
    args = p.parse_args()
    space = json.loads(pathlib.Path(args.space).read_text())
    out = pathlib.Path(args.out).resolve()
    if args.summarize:
        write_results(out, sorted(space))
        print((out / "results.md").read_text())
        return

    import ray
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search.basic_variant import BasicVariantGenerator

    with open(args.base, "rb") as f:
        base = tomllib.load(f)
    # A `base` key names a file beside args.base; each trial's sweep.toml lives elsewhere.
    if "base" in base:
        base["base"] = str((pathlib.Path(args.base).parent / base["base"]).resolve())
    out.mkdir(parents=True, exist_ok=True)
    (out / "space.json").write_text(json.dumps({"base": args.base, "space": space, "samples": args.samples, "rung_minutes": args.rung_minutes, "rung_steps": args.rung_steps, "rungs": args.rungs, "reduction": args.reduction, "grace": args.grace, "val_trials": args.val_trials, "validation_seed": VALIDATION_SEED}, indent=1) + "\n")
    ray.init(num_cpus=args.num_cpus, include_dashboard=False)
    param_space = {
        "values": sample_space(space),
        "base": json.dumps(base),
        "rungs": args.rungs,
        "rung_minutes": args.rung_minutes,
        "rung_steps": args.rung_steps,
        "val_trials": args.val_trials,
        "out": str(out),
        "hrlnav": str(pathlib.Path(args.hrlnav).resolve()),
    }
    asha = ASHAScheduler(time_attr="rung", max_t=args.rungs, grace_period=args.grace, reduction_factor=args.reduction)
    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": 1}),
        param_space=param_space,
        tune_config=tune.TuneConfig(metric="val_success", mode="max", scheduler=asha, num_samples=args.samples, search_alg=BasicVariantGenerator(random_state=args.seed)),
        run_config=tune.RunConfig(name="hrlnav-search", storage_path=str(out / "tune"), verbose=1),
    )
    results = tuner.fit()
    del results
    write_results(out, sorted(space))
    print((out / "results.md").read_text())
    ray.shutdown()


if __name__ == "__main__":
    main()
