"""The evaluation command (issue 5): files, columns, determinism, errors."""

import csv

import pytest

from train.__main__ import main
from train.evaluate import RESULT_COLUMNS


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_evaluate_writes_the_files_and_is_deterministic(tmp_path, capsys):
    args = ["evaluate", "--policy", "slip_tracking", "rule_based", "--suite", "quick"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "| policy | friction_model |" in out
    assert "| friction_model | rule_based | slip_tracking |" in out  # side by side
    a = tmp_path / "a"
    for name in ("results.csv", "summary.csv", "summary.md", "distance_ratio.png",
                 "run.json", "traces/parameter_based_noise3_v15.png"):
        assert (a / name).exists(), name
    rows = _rows(a / "results.csv")
    assert len(rows) == 6 and list(rows[0]) == list(RESULT_COLUMNS)
    for required in ("scenario", "policy", "friction_model", "theta", "v0",
                     "stopping_distance_m", "ideal_distance_m", "locked_fraction",
                     "mu_hat_rmse", "v_hat_rmse"):
        assert required in rows[0]
    for r in rows:
        assert float(r["distance_ratio"]) > 1.0
        assert float(r["stopping_distance_m"]) == pytest.approx(
            float(r["distance_ratio"]) * float(r["ideal_distance_m"]))
    assert main(args + ["--out", str(tmp_path / "b"), "--no-plots"]) == 0
    assert _rows(tmp_path / "b" / "results.csv") == rows


def test_bad_policy_gives_a_clear_error_and_exit_code(tmp_path, capsys):
    assert main(["evaluate", "--policy", "nonsense", "--suite", "quick", "--out",
                 str(tmp_path)]) == 2
    assert "neither a controller" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["evaluate", "--policy", "slip_tracking", "--suite", "huge", "--out",
              str(tmp_path)])
