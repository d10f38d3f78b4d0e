"""The seed study's table (train.study) on hand-made evaluation rows."""

import pytest

from train.study import main, seed_table


def _row(policy, model, ratio, locked=0.0):
    return {"policy": policy, "friction_model": model, "distance_ratio": ratio,
            "locked_fraction": locked}


def test_seed_table_gives_per_run_means_their_spread_and_the_worst_episode():
    rows = [
        _row("s0", "a", 1.0), _row("s0", "a", 1.2), _row("s0", "b", 1.1, 0.01),
        _row("s1", "a", 1.1), _row("s1", "a", 1.1), _row("s1", "b", 1.3),
        _row("slip_tracking", "a", 1.05), _row("slip_tracking", "b", 1.15),
    ]
    table = seed_table(rows, ["s0", "s1"], ["slip_tracking"])
    assert table["a"]["runs"] == pytest.approx([1.1, 1.1])
    assert table["a"]["std"] == pytest.approx(0.0)
    assert table["b"]["mean"] == pytest.approx(1.2)
    assert table["b"]["std"] == pytest.approx(0.1414213562, rel=1e-6)  # sample std of 1.1, 1.3
    assert table["all"]["runs"] == pytest.approx([3.3 / 3, 3.5 / 3])
    assert table["all"]["worst"] == pytest.approx(1.3)
    assert table["all"]["locked_fraction"] == pytest.approx(0.01)
    assert table["all"]["slip_tracking"] == pytest.approx(1.1)


def test_missing_run_folder_is_a_clear_error(tmp_path, capsys):
    assert main(["--runs", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert "final_model.zip' does not exist" in capsys.readouterr().err
