"""The benchmark script still runs end to end (a smoke run: its numbers are not asserted; speed is
measured by running the script, not by timed tests)."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_benchmark_quick_run_writes_every_section(tmp_path):
    out = tmp_path / "b.json"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark.py"), "--quick", "--json", str(out)],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    assert {"machine", "throughput", "solves", "chain_scale", "scenario_scale", "cold_start", "problem_times",
            "parallel_starts", "seeding", "peak_flops_per_core"} <= set(data)
    assert data["solo12_agreement"] < 1e-9                  # the compared routes compute the same R
    for row in data["solves"]:
        assert row["sigma_max"] >= 0 and row["seconds"] > 0
    assert data["seeding"]["runs"] > 0 and data["peak_flops_per_core"] > 0
    now = data["problem_times"]["now"]
    assert now["ideal-leg"]["solver"] == "Gauss-Newton" and now["ideal-leg (IPOPT alone)"]["ipopt"] == "Solve_Succeeded"
    assert any(row["method"].startswith("kernel") and row["gflops"] > 0 for row in data["throughput"])
    for section in ("R throughput", "Every bundled problem", "--starts 8", "Reaching the global optimum", "Solves",
                    "Scale in chain length", "Scale in scenarios", "Whole processes"):
        assert section in r.stdout


def test_study_benchmark_quick_run_prints_every_route(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark_study.py"), "--quick"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr
    for route in ("serial shell loop", "legopt study --workers 1", "legopt study --scheduler (Dask"):
        assert route in r.stdout
    assert "per task is overhead" in r.stdout
