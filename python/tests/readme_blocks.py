"""The python blocks of python/README.md, run as written (shared by test_readme.py, light venv,
and test_readme_tools.py, tools venv)."""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "python" / "README.md"


def blocks(kind):
    """The README's fenced blocks whose info string is exactly ``kind`` (``python`` or
    ``python tools``), in order."""
    text = README.read_text()
    return [m.group(1) for m in re.finditer(r"^```" + re.escape(kind) + r"\n(.*?)^```", text, re.M | re.S)]


def run_block(code, tmp_path):
    """Runs one block in a fresh interpreter from a folder that looks like a fresh clone's root
    (``scenarios/`` there; outputs land in the temporary folder)."""
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    script = tmp_path / "block.py"
    script.write_text(code)
    env = dict(os.environ)
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"README block failed:\n{code}\n--- stderr ---\n{r.stderr[-4000:]}"
    return r.stdout
