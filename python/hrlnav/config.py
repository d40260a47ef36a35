"""The ``config`` argument of the envs: a TOML file's path, a dict of the same sections, TOML
text, or None for the embedded defaults (configs/default.toml in the repository)."""

from __future__ import annotations

import os
from typing import Any, Mapping, Optional, Tuple


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"config value {v!r} has no TOML form")


def _dict_to_toml(d: Mapping[str, Any], prefix: str = "") -> str:
    lines, tables = [], []
    for key, value in d.items():
        if isinstance(value, Mapping):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    out = "\n".join(lines) + ("\n" if lines else "")
    for key, value in tables:
        name = f"{prefix}.{key}" if prefix else key
        out += f"\n[{name}]\n" + _dict_to_toml(value, name)
    return out


def config_text(config: Optional[Any]) -> Tuple[Optional[str], str]:
    """``(TOML text or None, its name for error messages)`` of a ``config`` argument."""
    if config is None:
        return None, "<embedded defaults>"
    if isinstance(config, Mapping):
        return _dict_to_toml(config), "<config dict>"
    if isinstance(config, os.PathLike) or (isinstance(config, str) and "\n" not in config and config.endswith(".toml")):
        path = os.fspath(config)
        with open(path, encoding="utf-8") as f:
            return f.read(), path
    if isinstance(config, str):
        return config, "<config text>"
    raise TypeError(f"config must be a TOML path, a dict, TOML text or None, not {type(config).__name__}")
