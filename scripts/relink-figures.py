#!/usr/bin/env python3
"""Rewrites the copies of Table 1's figures in README.md and docs/*.md from results/table.json
after `hrlnav report` has written it: every link `[x / y](results/table.md#<column>-<world>[-<figures>])`
(tests/numbers.rs's form) gets the cell's figures at the decimals it had, bold kept; a copy of
results/table.md's Table 1 (its header line, then its `| env | metric |` rows) gets that table's
rows. Prints each change; the prose around a figure is the writer's to reread.

    python3 scripts/relink-figures.py [--check]
"""

from __future__ import annotations

import itertools
import json
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
LINK = re.compile(r"\[([^\]\[]+)\]\(((?:\.\./)?results/table\.md)#([a-z0-9_,-]+)\)")
FIGURES = ("success", "spl", "collision", "timeout", "p3_stop_success", "p3_stop_spl")
WORLDS = ("rooms", "mazes", "lab")


def cell_figures(table: list) -> dict:
    """(column, world) -> {figure: mean} of every cell that has figures."""
    out = {}
    for c in table:
        m = c.get("mean")
        if not m:
            continue
        f = {"success": m["success"]["mean"], "spl": m["spl"]["mean"], "collision": m["collision"], "timeout": m["timeout"]}
        if m.get("p3_stop"):
            f["p3_stop_success"], f["p3_stop_spl"] = m["p3_stop"][0]["mean"], m["p3_stop"][1]["mean"]
        out[(c["agent"], c["world"])] = f
    return out


def address(fragment: str, n: int):
    """(column, world, figure names) of `<column>-<world>[-<figures>]` for n figures."""
    for world in WORLDS:
        key = f"-{world}"
        at = fragment.find(key)
        while at != -1:
            column, rest = fragment[:at], fragment[at + len(key):]
            if rest == "" or rest.startswith("-"):
                names = rest[1:].split(",") if rest else []
                if names == ["p3_stop"]:
                    names = ["p3_stop_success", "p3_stop_spl"]
                if not names:
                    names = ["success", "spl"][:n]
                return column, world, names
            at = fragment.find(key, at + 1)
    return None


def rewrite(text: str, cells: dict, where: str, changes: list) -> str:
    def one(m: re.Match) -> str:
        label, target, fragment = m.group(1), m.group(2), m.group(3)
        parts = [p.strip() for p in label.split(" / ")]
        plain = [p.replace("*", "").replace("`", "") for p in parts]
        if not all(re.fullmatch(r"-?\d+(\.\d+)?", p) for p in plain):
            return m.group(0)
        found = address(fragment, len(parts))
        if not found or (found[0], found[1]) not in cells or len(found[2]) != len(parts):
            return m.group(0)
        figures = cells[(found[0], found[1])]
        new_parts = []
        for part, p, name in zip(parts, plain, found[2]):
            if name not in figures:
                return m.group(0)
            decimals = len(p.split(".")[1]) if "." in p else 0
            value = f"{figures[name]:.{decimals}f}"
            new_parts.append(part.replace(p, value))
        new = f"[{' / '.join(new_parts)}]({target}#{fragment})"
        if new != m.group(0):
            changes.append(f"{where}: {label} -> {' / '.join(new_parts)} (#{fragment})")
        return new

    return LINK.sub(one, text)


def copy_rows(text: str, table_md: str, where: str, changes: list) -> str:
    """Under a line equal to table.md's Table 1 header, each row that table.md has (the same env
    and metric) becomes table.md's row."""
    lines = table_md.splitlines()
    header = next(l for l in lines if l.startswith("| env | metric |"))
    key = lambda l: tuple(c.strip() for c in l.split("|")[1:3])
    block = itertools.takewhile(lambda l: l.startswith("|"), lines[lines.index(header) + 2:])
    rows = {key(l): l for l in block}
    out, under = [], False
    for n, line in enumerate(text.split("\n")):
        if line == header:
            under = True
        elif under and not line.startswith("|"):
            under = False
        elif under and key(line) in rows and rows[key(line)] != line:
            changes.append(f"{where}:{n + 1}: Table 1's row {' '.join(key(line))} from results/table.md")
            line = rows[key(line)]
        out.append(line)
    return "\n".join(out)


def main() -> int:
    check = "--check" in sys.argv[1:]
    cells = cell_figures(json.loads((ROOT / "results/table.json").read_text()))
    table_md = (ROOT / "results/table.md").read_text()
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    changes: list = []
    for path in files:
        text = path.read_text()
        where = str(path.relative_to(ROOT))
        new = copy_rows(rewrite(text, cells, where, changes), table_md, where, changes)
        if new != text and not check:
            tmp = path.with_suffix(".md.tmp")
            tmp.write_text(new)
            tmp.replace(path)
    print("\n".join(changes) if changes else "every copy agrees with results/table.json")
    return 1 if check and changes else 0


if __name__ == "__main__":
    sys.exit(main())
