#!/usr/bin/env python3
"""The README.md of a run folder that scripts/cell-runs.sh made: how it trained (the spec, its
config, budget, threads and steps from stops.json), its validation curve (curve.txt), its p3
(train-p3.json), where the table evaluates it, and for the paper's design its failed validation
trials by kind (failures/failures.json) and its free choices (scripts/free-choices.py). Every
figure is read from the folder's own files. TAG, where given, is cell-runs.sh's: the folder holds
a candidate recipe for the cell, trained as its seeds are.

    python3 scripts/cell-readme.py OUT CONFIG SPEC "P3 OPTIONS" [TAG]
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import tomllib

LABELS = {
    "flat-paper": "flat, paper's design",
    "hrl-paper": "hierarchical, paper's design",
    "flat": "flat, beyond the paper",
    "hrl": "hierarchical, beyond the paper",
}

# src/eval/failures.rs's FailureKind, as the docs word each kind.
FAILURES = {
    "collision_goal_in_wall": "collision under L3's goal in a wall",
    "collision_subgoal_at_wall": "collision under L2's subgoal at a wall",
    "collision_clear_subgoal": "collision on the way to a clear subgoal",
    "collision_no_goals": "collision",
    "timeout_stuck": "time-out, stuck",
    "timeout_looping": "time-out, looping",
    "timeout_never_saw_target": "time-out, never saw the target",
    "timeout_saw_target": "time-out, saw the target",
}


def main(out: pathlib.Path, config: str, spec: str, p3_options: str, tag: str = "") -> str:
    column, world, sessions, *rest = spec.split(":")
    seed = int(rest[0]) if rest and rest[0] else 0
    cfg = tomllib.loads((out / "config.toml").read_text())
    stops = json.loads((out / "stops.json").read_text())
    budget = sum(float(m) for m in sessions.split())
    threads = sorted({s.get("threads") for s in stops if s.get("threads") is not None})
    last = stops[-1]
    up = "/".join([".."] * len(out.parts))
    cell = f"[{LABELS[column]} in {world}]({up}/results/table.md#{column}-{world})"
    lines = [
        f"# {LABELS[column]}, {world}, training seed {seed}" + (f", candidate `{tag}`" if tag else ""),
        "",
        (f"A training seed of a candidate recipe for the cell {cell} of Table 1, trained as the cell's seeds are and "
         "judged against them on validation seeds; `docs/experiments.md` says which recipe the cell holds and why."
         if tag else
         f"A training seed of the cell {cell} of Table 1; "
         f"`hrlnav report` evaluates it on the table's 1000 trials and writes `eval.json` here."),
        "",
        f"Evaluated: `hrlnav eval --env {world} --agent {cfg['agent']} --run {out} --trials 1000 --json"
        + ("" if column.endswith("paper") else " --shield-margin 0.03")
        + "` (" + ("the table's trials, evaluated once the recipe was chosen on validation seeds" if tag else
                 "what `hrlnav report --shield-margin 0.03` runs for this seed") + "; `--stop p3` besides for a hierarchy).",
        "",
        f"Config: [`{config}`]({up}/{config}) as resolved in [`config.toml`](config.toml), with `train.seed` = {cfg['train']['seed']}; "
        "the config's comments say why it sets what it sets.",
        "",
        f"Trained: `THREADS={','.join(map(str, threads)) or '?'} " + (f"CONFIG={config} TAG={tag} " if tag else "") + f"scripts/cell-runs.sh \"{spec}\"` "
        f"(`hrlnav train --minutes` sessions of {sessions} minutes, the world's budget of {budget:g} minutes; "
        f"{len(stops)} sessions in [`stops.json`](stops.json)): {last['step']:,} env steps in {last['wall_s']:,.0f} s "
        f"with {', '.join(map(str, threads)) or 'unrecorded'} thread(s), beside one other run on 2 cores.",
        "",
        "Validation after each session ([`curve.txt`](curve.txt): wall seconds, env steps, success, SPL, collision "
        "over 200 trials, seeds 2000000 + i" + (", behind the 3 cm safety filter" if not column.endswith("paper") else ", no filter") + "):",
        "",
    ]
    lines += ["    " + row for row in (out / "curve.txt").read_text().splitlines()]
    p3_file = out / "train-p3.json"
    if p3_file.exists():
        p3 = json.loads(p3_file.read_text())
        lines += [
            "",
            f"**p3** ([`p3.bpk`](p3.bpk), replacing the `p3` of `policy.bpk`), retrained on the frozen hierarchy "
            f"([`train-p3.json`](train-p3.json)): `hrlnav train-p3 --run RUN {p3_options}`. On its "
            f"{p3['validation_episodes']} validation episodes: threshold {p3['settings']['threshold']}, precision "
            f"{p3['precision']:.3f}, recall {p3['recall']:.3f}, success with p3 stopping {p3['validation_stop_success']:.3f}.",
        ]
    failures = out / "failures" / "failures.json"
    if failures.exists():
        f = json.loads(failures.read_text())
        kinds = "; ".join(f"{FAILURES.get(k, k)}: {n}" for k, n in sorted(f["counts"].items(), key=lambda kv: -kv[1]))
        lines += [
            "",
            "## Failures by kind",
            "",
            f"`hrlnav eval --agent {cfg['agent']} --run RUN --trials 200 --seed 2000000 --failures failures` (validation trials, "
            f"[`failures/`](failures/failures.json), a picture of one trial of each kind): {f['failed']} of {f['trials']} "
            f"failed: {kinds}. What the seeds' counts show, and why the cell is short: "
            f"[`docs/experiments.md`]({up}/docs/experiments.md), \"Table 1 like for like\".",
        ]
    if column.endswith("paper"):
        table = subprocess.run([sys.executable, "scripts/free-choices.py", str(out)], check=True, capture_output=True, text=True).stdout
        lines += ["", "## Free choices", "",
                  "Every value the paper leaves open, as this run trained with it (`python3 scripts/free-choices.py "
                  f"{out}`), beside the paper's words and HAC's reference code (Levy et al.).", "", table.rstrip()]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(main(pathlib.Path(sys.argv[1]), *sys.argv[2:6]))
