"""Shared paths and helpers of the dlguard package tests."""

import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared"
GOLDEN = REPO / "crates" / "highway" / "tests" / "data"


def dlguard_binary():
    """The built `dlguard` command (DLGUARD_BIN, the cargo target dirs, or PATH), or None."""
    candidates = [os.environ.get("DLGUARD_BIN")]
    target = os.environ.get("CARGO_TARGET_DIR")
    if target:
        candidates.append(str(Path(target) / "release" / "dlguard"))
    candidates += [str(REPO / "target" / "release" / "dlguard"), shutil.which("dlguard")]
    for c in candidates:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return c
    return None


def need_shared(sub: str) -> Path:
    p = SHARED / sub
    if not p.exists():
        pytest.skip(f"SKIP: {p} is absent (../shared beside the checkout)")
    return p
