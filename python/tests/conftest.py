import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    """The repository's root (the committed runs live under results/)."""
    return ROOT


@pytest.fixture(scope="session")
def hrlnav_bin() -> str:
    """The CLI the Rust suite built (HRLNAV_BIN, or under CARGO_TARGET_DIR when it is set)."""
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR") or ROOT / "target")
    path = os.environ.get("HRLNAV_BIN") or str(target / "release" / "hrlnav")
    assert pathlib.Path(path).is_file(), f"{path}: build the CLI first (cargo build --release)"
    return path


# The tests run on the CPU backend: the reference, on every machine.
os.environ.setdefault("HRLNAV_TEST_BACKEND", "cpu")
BACKEND = os.environ["HRLNAV_TEST_BACKEND"]
