"""The result tools that the results cards are written with: tools/results/compare_table4.py,
tools/bench/window_medians.py and tools/reference/bench_sb3.py."""
import json
import pathlib
import subprocess
import sys

import pytest

TOOLS = pathlib.Path(__file__).resolve().parents[2] / "tools"
sys.path.insert(0, str(TOOLS / "results"))
import compare_table4  # noqa: E402


def test_the_difference_interval_is_newcombes_hybrid_score_interval():
    # Newcombe (1998), Statistics in Medicine 17, 873-890, Table II, method 10:
    # 56/70 against 48/80 gives 0.0524 to 0.3339.
    low, high = compare_table4.difference_interval((48, 80), (56, 70))
    assert low == pytest.approx(5.24, abs=0.01) and high == pytest.approx(33.39, abs=0.01)
    # Equal proportions: an interval around zero, symmetric.
    low, high = compare_table4.difference_interval((90, 100), (90, 100))
    assert low == pytest.approx(-high) and low < 0 < high


def write_table(folder, pcts):
    folder.mkdir()
    rows = [{"name": name, "success_pct": pct} for name, pct in pcts.items()]
    (folder / "table4.json").write_text(json.dumps({"episodes": 100, "rows": rows}))
    return str(folder)


def test_twins_are_compared_cell_by_cell(tmp_path):
    a = [write_table(tmp_path / f"a{i}", {"can": 100.0, "carton": 95.0}) for i in range(2)]
    b = [write_table(tmp_path / "b0", {"can": 100.0, "carton": 70.0}), write_table(tmp_path / "b1", {"can": 100.0, "carton": 94.0})]
    args = ["--a", "parity=" + ",".join(a), "--b", "fast=" + ",".join(b)]
    out = subprocess.run([sys.executable, str(TOOLS / "results" / "compare_table4.py"), *args], capture_output=True, text=True, check=True)
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    assert summary["policies"] == 2
    assert summary["largest_mean_shortfall_pts"] == pytest.approx(13.0)
    assert summary["largest_pair_shortfall_pts"] == pytest.approx(25.0)
    # 164 of 200 against 190 of 200: clearly more than 2 points below; the can is not.
    assert summary["cells_clearly_more_than_2_pts_below"] == ["carton"]


def test_a_missing_table_is_one_clear_error(tmp_path):
    args = ["--a", f"parity={tmp_path / 'none'}", "--b", f"fast={tmp_path / 'none'}"]
    out = subprocess.run([sys.executable, str(TOOLS / "results" / "compare_table4.py"), *args], capture_output=True, text=True)
    assert out.returncode != 0 and "table4.json" in out.stderr


def test_window_medians_takes_each_runs_median_and_the_ratios(tmp_path):
    lines = tmp_path / "lines"
    lines.write_text(
        '1 ours {"env_steps_per_s": 30}\n2 ours {"env_steps_per_s": 50}\n3 ours {"env_steps_per_s": 40}\n'
        '1 sb3 {"rows": [{"algo": "sac", "env_steps_per_s": 10}]}\n2 sb3 {"rows": [{"algo": "sac", "env_steps_per_s": 8}]}\n'
    )
    out = subprocess.run([sys.executable, str(TOOLS / "bench" / "window_medians.py"), str(lines), "--bench", "w", "--ratio", "x=ours/sb3"],
                         capture_output=True, text=True, check=True)
    report = json.loads(out.stdout)
    assert report == {"bench": "w", "median_env_steps_per_s": {"ours": 40, "sb3": 9.0}, "x": pytest.approx(40 / 9)}
    lines.write_text('1 ours {"env_steps_per_s": 30}\n2 ours not json\n')
    out = subprocess.run([sys.executable, str(TOOLS / "bench" / "window_medians.py"), str(lines), "--bench", "w"], capture_output=True, text=True)
    assert out.returncode != 0 and f"{lines} line 2" in out.stderr


def test_bench_sb3_times_an_off_policy_learner_and_refuses_a_vector_of_envs():
    args = ["--env", "null", "--algo", "td3", "--steps", "40", "--warmup", "30"]
    out = subprocess.run([sys.executable, str(TOOLS / "reference" / "bench_sb3.py"), *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["bench"] == "sb3_offpolicy" and report["algo"] == "td3" and report["env_steps_timed"] == 40
    assert report["env_steps_per_s"] > 0 and report["torch_threads"] == 1
    out = subprocess.run([sys.executable, str(TOOLS / "reference" / "bench_sb3.py"), "--algo", "sac", "--envs", "4"], capture_output=True, text=True)
    assert out.returncode != 0 and "one env" in out.stderr
