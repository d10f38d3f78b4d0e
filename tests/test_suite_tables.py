"""The standard and surfaces tables of every baseline and shipped policy against the
record ``benchmarks/suite_tables.json`` (made at commit 519511c), to the bit: a sample of
stops here, every stop of both suites in the slow test."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from train.evaluate import in_action_mode, run_episode
from train.scenarios import get_suite

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from suite_tables import COLUMNS, RUNS, cpu_name  # noqa: E402

RECORD = json.loads((ROOT / "benchmarks" / "suite_tables.json").read_text())
SAMPLE = {  # per suite: a road or surface change, and 3 % noise or a steady surface
    "standard": ("parameter_based_dry_to_icy", "lugre_pseudo_static_noise3"),
    "surfaces": ("burckhardt_dry_asphalt_to_snow", "magic_formula_wet_v20"),
}

needs_record_cpu = pytest.mark.skipif(
    cpu_name() != RECORD["cpu"],
    reason=f"the record's last bits are of a {RECORD['cpu']} (fused multiply-adds)")


def label(policy: str) -> str:
    return "shipped_" + policy.split(":", 1)[1] if ":" in policy else policy


CASES = [(suite, mode, policy, name)
         for (suite, mode), policies in RUNS.items() for policy in policies
         for name in SAMPLE[suite]]


@needs_record_cpu
@pytest.mark.parametrize("suite, mode, policy, name", CASES)
def test_a_sample_of_stops_is_the_record_to_the_bit(suite, mode, policy, name):
    scenarios = get_suite(suite)
    index = next(k for k, s in enumerate(scenarios) if s.name == name)
    scenario = scenarios[index]
    if mode != "pressure":
        scenario = in_action_mode([scenario], mode)[0]
    row, _ = run_episode(policy, scenario, index)
    expected = RECORD["tables"][f"{suite}|{mode}"][label(policy)][name]
    assert {c: repr(row[c]) for c in COLUMNS} == expected


@pytest.mark.slow
@needs_record_cpu
def test_every_stop_of_both_suites_is_the_record_to_the_bit():
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "suite_tables.py"), "--check",
         str(ROOT / "benchmarks" / "suite_tables.json")],
        capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    assert "the same to the bit" in result.stdout
