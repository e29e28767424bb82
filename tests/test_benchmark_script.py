"""The benchmark scripts still run end to end (a smoke run: their numbers are not asserted; speed is
measured by running the scripts, not by timed tests), and the study benchmark reads Dask's
scheduler file only once it is whole."""
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import script

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
@pytest.mark.subprocess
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


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.dask
def test_study_benchmark_quick_run_prints_every_route(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark_study.py"), "--quick"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=900)
    assert r.returncode == 0, r.stderr
    for route in ("serial shell loop", "local, 1 worker, cold cache", "local, 1 worker, warm cache", "local pool, 2 workers",
                  "Dask, 1 worker", "Dask, 2 workers", "Dask, 2 workers, no nannies", "CPU s over the run: scheduler",
                  "overhead ms/task", "cold against warm cache", "2 workers against 1", "without nannies",
                  "at task 100", "at the end"):
        assert route in r.stdout
    assert "120 tasks in" in r.stdout and ", 0 not" in r.stdout        # the long run's tasks all solved


def test_the_study_benchmark_waits_for_the_whole_scheduler_file(tmp_path):
    """``dask scheduler`` writes scheduler.json in more than one write, and the script once read it
    as soon as it existed (JSONDecodeError on half a file).  Written here in two halves 0.3 s apart:
    the address comes back, and only after the second half went in."""
    f = tmp_path / "scheduler.json"
    text = json.dumps({"type": "Scheduler", "id": "Scheduler-1", "address": "tcp://127.0.0.1:40123", "services": {}})
    f.write_text(text[:len(text) // 2])
    with pytest.raises(json.JSONDecodeError):
        json.loads(f.read_text())                    # what the script used to do with it
    second_half = threading.Event()

    def finish():
        time.sleep(0.3)
        second_half.set()
        with f.open("a") as out:
            out.write(text[len(text) // 2:])
    writer = threading.Thread(target=finish)
    writer.start()
    try:
        assert script("benchmark_study").scheduler_address(f, timeout=30) == "tcp://127.0.0.1:40123"
        assert second_half.is_set()
    finally:
        writer.join()


def test_a_scheduler_file_that_never_completes_is_one_clear_error(tmp_path):
    bench = script("benchmark_study")
    f = tmp_path / "scheduler.json"
    f.write_text('{"type": "Scheduler", "address": "tcp://127.')
    with pytest.raises(SystemExit, match=r"scheduler.json: not complete \(JSONDecodeError: .*\) after 0.3 s; the dask scheduler did not start"):
        bench.scheduler_address(f, timeout=0.3)

    class Exited:                                    # a scheduler process that has already ended
        returncode = 1

        def poll(self):
            return self.returncode
    with pytest.raises(SystemExit, match=r"none.json: the dask scheduler exited with status 1; the file is not written"):
        bench.scheduler_address(tmp_path / "none.json", Exited(), timeout=30)


@pytest.mark.slow
@pytest.mark.subprocess
def test_busy_kernel_benchmark_quick_run_prints_both_conditions(tmp_path):
    """benchmark_busy.py end to end: it checks itself that default threads, one thread and the
    previous OpenMP kernel give the same R, and prints every route in both conditions."""
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark_busy.py"), "--quick"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr
    for condition in ("| idle |", "| one core held by another process |"):
        for route in ("batch_R, 1 thread", "batch_R, default threads", "previous kernel (OpenMP static)"):
            assert sum(condition in line and route in line for line in r.stdout.splitlines()) == 1, (condition, route)
