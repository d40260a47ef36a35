"""scripts/relink-figures.py: a copy of Table 1 in a Markdown file takes results/table.md's rows."""

import importlib.util


def load(root):
    spec = importlib.util.spec_from_file_location("relink", root / "scripts" / "relink-figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


TABLE = """# Table 1

| env | metric | ours |
| --- | --- | --- |
| rooms | success | 0.827 |
| mazes | success | 0.375 |

## Details

| env | metric | other |
| --- | --- | --- |
| mazes | success | 9.999 |
"""


def test_a_stale_copy_of_table_1_gets_the_table_rows_and_nothing_else_changes(root):
    relink = load(root)
    readme = "intro\n\n| env | metric | ours |\n| --- | --- | --- |\n| rooms | success | 0.789 |\n| mazes | success | 0.375 |\n\n| mazes | success | 0.269 |\n"
    changes = []
    out = relink.copy_rows(readme, TABLE, "README.md", changes)
    assert out == readme.replace("0.789", "0.827")
    assert changes == ["README.md:5: Table 1's row rooms success from results/table.md"]
    again = []
    assert relink.copy_rows(out, TABLE, "README.md", again) == out and again == []
