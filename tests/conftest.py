"""Shared pytest fixtures: the reference data directory and MotionBenchMaker scenes."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parent
if str(TESTS_DIR) not in sys.path:  # make `import reference` work whatever the import mode
    sys.path.insert(0, str(TESTS_DIR))

# The 7 MotionBenchMaker Fetch problem sets.
MBM_SETS = (
    "bookshelf_small",
    "bookshelf_tall",
    "bookshelf_thin",
    "box",
    "cage",
    "table_pick",
    "table_under_pick",
)


def shared_data_dir() -> Path:
    """Reference data root: $FIREWARP_SHARED, else <repo>/../shared/data."""
    env = os.environ.get("FIREWARP_SHARED")
    return Path(env).expanduser() if env else REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    d = shared_data_dir()
    if not d.is_dir():
        pytest.skip(
            f"reference data directory {d} not found (set FIREWARP_SHARED to the folder holding "
            "fetch/ and mbm/)"
        )
    return d


@pytest.fixture(scope="session")
def fetch_files(shared_data: Path) -> tuple[Path, Path]:
    """(spherized URDF, SRDF) of the reference Fetch description."""
    urdf = shared_data / "fetch" / "fetch_spherized.urdf"
    srdf = shared_data / "fetch" / "fetch.srdf"
    missing = [str(p) for p in (urdf, srdf) if not p.is_file()]
    if missing:
        pytest.skip(f"reference Fetch description missing: {', '.join(missing)}")
    return urdf, srdf


def mbm_scene_path(shared: Path, set_name: str, index: int = 1) -> Path:
    return shared / "mbm" / "problems" / set_name / f"scene{index:04d}.yaml"


@pytest.fixture(scope="session")
def mbm_scene_file(shared_data: Path):
    """Factory: mbm_scene_file(set_name, index=1) -> Path of `mbm/problems/<set>/sceneNNNN.yaml`."""

    def get(set_name: str, index: int = 1) -> Path:
        p = mbm_scene_path(shared_data, set_name, index)
        if not p.is_file():
            pytest.skip(f"MBM scene {p} not found")
        return p

    return get


# Lines the comparison tests want shown even without `-s` (agreement numbers).
SUMMARY: list[str] = []


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if SUMMARY:
        terminalreporter.section("collision agreement (firewarp vs numpy reference)")
        for line in SUMMARY:
            terminalreporter.write_line(line)
