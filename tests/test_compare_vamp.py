"""scripts/compare_vamp.py: VAMP is a baseline, not a dependency; without it the script says so and exits 0."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
SCRIPT = REPO_ROOT / "scripts" / "compare_vamp.py"


def test_skips_cleanly_without_vamp():
    # sys.modules["vamp"] = None makes `import vamp` fail whether or not this python has VAMP.
    code = ("import runpy, sys; sys.modules['vamp'] = None; "
            f"sys.argv = [{str(SCRIPT)!r}, '--sets', 'box', '--ids', '1']; "
            f"runpy.run_path({str(SCRIPT)!r}, run_name='__main__')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO_ROOT)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("compare_vamp: skipped, VAMP is not importable"), done.stdout


def test_sampler_names_carry_a_sigma2():
    import runpy

    import pytest

    main = runpy.run_path(str(SCRIPT))["main"]
    for bad in (["--sampler", "uniform~0.3", "--db", "d.npz"], ["--sampler", "static-connect~0", "--db", "d.npz"],
                ["--sampler", "static-connect~x", "--db", "d.npz"]):
        with pytest.raises(SystemExit, match="bad --sampler"):
            main(bad, require_vamp=False)


def test_every_script_prints_its_help():
    """A '%' left unescaped in an argparse help string breaks `--help` alone (argparse formats it then)."""
    for script in sorted((REPO_ROOT / "scripts").glob("*.py")):
        done = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=120,
                              cwd=REPO_ROOT)
        assert done.returncode == 0 and "usage:" in done.stdout.lower(), f"{script.name}: {done.stderr[-400:]}"
