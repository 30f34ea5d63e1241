"""Ctrl-C during a benchmark: one line on stderr and exit 130, never a traceback."""
import ast
import os
import signal
import subprocess
import sys
import time

import pytest

from scripts import BENCHMARKS
from terminal import sigint_at_default

SCRIPTS = sorted(p for p in BENCHMARKS.glob("*.py") if p.name != "interruptible.py")


def _main_block_runs_through_interruptible(path) -> bool:
    """Whether ``if __name__ == "__main__":`` calls ``interruptible.run`` or ``main`` catches
    KeyboardInterrupt itself (the four whose message says what was being done)."""
    tree = ast.parse(path.read_text())
    for node in tree.body:
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
            if "interruptible" in ast.unparse(node):
                return True
    return any(isinstance(n, ast.ExceptHandler) and n.type is not None and "KeyboardInterrupt" in ast.unparse(n.type)
               for n in ast.walk(tree))


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: p.name)
def test_every_benchmark_handles_ctrl_c(path):
    assert _main_block_runs_through_interruptible(path), f"{path.name}: Ctrl-C would print a traceback"


def test_sigint_gives_one_line_and_exit_130(tmp_path):
    """A real SIGINT to a script that runs ``interruptible.run``, as a benchmark does."""
    script = tmp_path / "slow.py"
    script.write_text(
        "import sys, time\n"
        f"sys.path.insert(0, {str(BENCHMARKS)!r})\n"
        "def main():\n"
        "    print('ready', flush=True)\n"
        "    time.sleep(60)\n"
        "    return 0\n"
        "from interruptible import run\n"
        "run(main)\n")
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONUNBUFFERED": "1"}, preexec_fn=sigint_at_default)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert err.strip() == "interrupted"
