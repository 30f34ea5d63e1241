"""`epigraph-vo train` under torchrun: 2 CPU processes on the gloo backend, one tiny epoch."""
import csv
import os
import subprocess
import sys

from epigraph_vo.network.checkpoint import load_network
from test_network_train import write_tiny


def test_torchrun_two_processes_on_gloo(tmp_path):
    out = tmp_path / "ddp"
    cfg = write_tiny(tmp_path, data={"pairs": 12, "val_fraction": 0.25, "sim": {"n_matches": 200}})
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           "-m", "epigraph_vo.cli", "train", "--config", cfg, "--out", str(out)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = list(csv.DictReader(open(out / "train_log.csv")))
    assert len(rows) == 1  # one writer (rank 0), one row per epoch
    assert proc.stderr.count("best epoch 1") == 1  # and one voice
    model, ckpt = load_network(out / "best.pt")
    assert "9 train / 3 validation" in ckpt["data"]
    assert not any(k.startswith("module.") for k in ckpt["state_dict"])  # unwrapped from DDP
