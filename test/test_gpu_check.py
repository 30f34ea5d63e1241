"""benchmarks/gpu_check.py, run on the CPU in its quick mode: every step of the GPU check runs and
lands in its JSON; asked for CUDA where there is none, it says so in one line and exits 2."""
import json
import math

import pytest

torch = pytest.importorskip("torch")

from scripts import BENCHMARKS, load_script

SCRIPT = BENCHMARKS / "gpu_check.py"


@pytest.fixture(scope="module")
def gpu_check():
    return load_script(SCRIPT)


@pytest.fixture(scope="module")
def cpu_report(gpu_check, tmp_path_factory):
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("gpu_check") / "report.json"
    assert gpu_check.main(["--device", "cpu", "--quick", "--out", str(out)]) == 0
    return json.loads(out.read_text())


def test_every_step_is_measured_on_the_cpu(cpu_report):
    rows = cpu_report["rows"]
    steps = {r["step"] for r in rows}
    assert steps == {"loftr", "graph", "network", "replay"}
    assert all(math.isfinite(r["median_ms"]) and r["median_ms"] > 0 and r["peak_mb"] > 0 for r in rows)
    assert cpu_report["device"] == "cpu" and cpu_report["loftr_weights"].startswith("random")
    # two sizes, fp32 only (fp16 is CUDA's autocast); each LoFTR pair yields matches
    loftr = [r for r in rows if r["step"] == "loftr"]
    assert [r["setting"] for r in loftr] == ["320x96 fp32", "160x48 fp32"]
    assert all(r["matches"] > 0 for r in loftr)
    replay = [r for r in rows if r["step"] == "replay"]
    assert len(replay) == 2 and all(r["n"] == 4 for r in replay)


def test_every_shipped_network_runs_single_and_batched(cpu_report):
    from epigraph_vo.solvers.network import available_models

    network = [r["setting"] for r in cpu_report["rows"] if r["step"] == "network"]
    for arch in {name.partition("/")[0] for name in available_models()}:
        assert f"{arch}/regression, 1 pair" in network
        assert f"{arch}/regression, batch of 2" in network
    assert len(network) == 2 * len({(n.partition("/")[0], not n.endswith("/regression"))
                                    for n in available_models()})


def test_without_cuda_it_exits_2_with_one_line(gpu_check, tmp_path, capsys):
    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    out = tmp_path / "report.json"
    assert gpu_check.main(["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("gpu_check: no CUDA device") and "\n" not in err and "--device cpu" in err
    assert not out.exists()
