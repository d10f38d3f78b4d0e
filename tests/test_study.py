"""The seed study (``python -m train study``): its table on hand-made evaluation rows, and
its one-line errors."""

import pytest

from train.__main__ import main
from train.study import seed_table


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
    assert main(["study", "--runs", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert "final_model.zip' does not exist" in capsys.readouterr().err


def test_sweep_config_without_a_sweep_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["study", "--runs", "a", "--sweep-config", "c0", "--out", str(tmp_path / "o")])
    assert stop.value.code == 2
    assert "--sweep-config needs --sweep" in capsys.readouterr().err


def _sweep_folder(tmp_path, rows):
    """A sweep folder's sweep.csv (train.sweep_report's columns) with the given
    (trial, config, status) rows."""
    from train.sweep_report import CSV_COLUMNS

    folder = tmp_path / "sweep"
    folder.mkdir()
    lines = [",".join(CSV_COLUMNS)]
    for trial, config, status in rows:
        cells = {c: "" for c in CSV_COLUMNS} | {"trial": trial, "config": config,
                                                "status": status, "run_dir": f"runs/{trial}"}
        lines.append(",".join(cells[c] for c in CSV_COLUMNS))
    (folder / "sweep.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_a_sweep_folder_gives_the_finished_runs_of_one_configuration(tmp_path):
    from train.sweep_report import sweep_runs

    folder = _sweep_folder(tmp_path, [("c0_s0", "c0", "finished"), ("c0_s1", "c0", "failed"),
                                      ("c1_s0", "c1", "finished"), ("c1_s1", "c1", "finished")])
    assert sweep_runs(folder, "c1") == [folder / "runs/c1_s0", folder / "runs/c1_s1"]
    assert sweep_runs(folder, "c0") == [folder / "runs/c0_s0"]
    with pytest.raises(ValueError, match=r"2 configurations \(c0, c1\); choose one"):
        sweep_runs(folder)
    with pytest.raises(ValueError, match="no finished trial of configuration 'c7'"):
        sweep_runs(folder, "c7")


@pytest.mark.parametrize("argv, match", [
    (["--sweep", "nope"], "is not a sweep folder (no sweep.csv)"),
    (["--sweep", "SWEEP"], "choose one with --sweep-config"),
    (["--sweep", "SWEEP", "--sweep-config", "c1"], "runs/c1_s0/final_model.zip' does not exist"),
])
def test_study_of_a_sweep_folder_errors_are_one_line(tmp_path, capsys, argv, match):
    folder = _sweep_folder(tmp_path, [("c0_s0", "c0", "finished"), ("c1_s0", "c1", "finished")])
    argv = [str(folder) if a == "SWEEP" else str(tmp_path / a) if a == "nope" else a
            for a in argv]
    assert main(["study", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1, err
