"""The result tools under tools/ that the results cards are written with."""
import json
import pathlib
import subprocess
import sys

import pytest

TOOLS = pathlib.Path(__file__).resolve().parents[2] / "tools"
sys.path.insert(0, str(TOOLS))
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
    out = subprocess.run([sys.executable, str(TOOLS / "compare_table4.py"), *args], capture_output=True, text=True, check=True)
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    assert summary["policies"] == 2
    assert summary["largest_mean_shortfall_pts"] == pytest.approx(13.0)
    assert summary["largest_pair_shortfall_pts"] == pytest.approx(25.0)
    # 164 of 200 against 190 of 200: clearly more than 2 points below; the can is not.
    assert summary["cells_clearly_more_than_2_pts_below"] == ["carton"]


def test_a_missing_table_is_one_clear_error(tmp_path):
    args = ["--a", f"parity={tmp_path / 'none'}", "--b", f"fast={tmp_path / 'none'}"]
    out = subprocess.run([sys.executable, str(TOOLS / "compare_table4.py"), *args], capture_output=True, text=True)
    assert out.returncode != 0 and "table4.json" in out.stderr
