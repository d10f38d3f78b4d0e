"""The standard and surfaces tables of every baseline and shipped policy, to the bit: a
record to check that a refactoring leaves every evaluated stop the same.

    python benchmarks/suite_tables.py --save FILE      # evaluate, write the record
    python benchmarks/suite_tables.py --check FILE     # evaluate, compare; exit 1 on a change
    python benchmarks/suite_tables.py --check FILE --from DIR [DIR ...]
                                                       # compare evaluate folders instead

It runs ``python -m train evaluate`` (a fresh interpreter per run, two at a time) on
both suites for the six controllers and ``pretrained:ppo`` in the pressure mode, and for
``peak_seeking``,
``slip_tracking``, ``rule_based`` and ``pretrained:ppo_valve`` in the valve mode, and
keeps, per suite, mode, policy and scenario, the stopping distance, its ratio to the ABS
ideal, the locked fraction and the observer's RMSEs as ``repr`` of the floats. The values
depend on the processor (fused multiply-adds where it has them): the record names the
CPU it was made on. ``benchmarks/suite_tables.json`` is the record of the 2-core CI
machine (AMD EPYC, AVX2 and FMA) at commit 519511c.
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ("slip_tracking", "slip_tracking_oracle", "full_pressure", "rule_based",
               "peak_tracking_oracle", "peak_seeking")
RUNS = {  # (suite, action mode) -> policies
    **{(suite, "pressure"): (*CONTROLLERS, "pretrained:ppo")
       for suite in ("standard", "surfaces")},
    **{(suite, "valve"): ("peak_seeking", "slip_tracking", "rule_based", "pretrained:ppo_valve")
       for suite in ("standard", "surfaces")},
}
COLUMNS = ("stopping_distance_m", "distance_ratio", "locked_fraction", "mu_hat_rmse",
           "v_hat_rmse")


def cpu_name() -> str:
    """The processor's model name (Linux), else ``platform.processor()``."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def read_results(folder: Path, table: dict, mode: str) -> None:
    """Add ``folder/results.csv``'s rows to ``table[suite|mode][policy][scenario]``."""
    run = json.loads((folder / "run.json").read_text())
    key = f"{run['suite']}|{mode}"
    with open(folder / "results.csv", newline="") as f:
        for row in csv.DictReader(f):
            table.setdefault(key, {}).setdefault(row["policy"], {})[row["scenario"]] = {
                c: row[c] for c in COLUMNS}


def evaluate_all(lanes: int = 2) -> dict:
    """Run every entry of ``RUNS``, ``lanes`` evaluations at a time, and return the
    table."""
    table: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        def run(entry):
            (suite, mode), policies = entry
            out = Path(tmp) / f"{suite}_{mode}"
            cmd = [sys.executable, "-m", "train", "evaluate", "--policy", *policies,
                   "--suite", suite, "--out", str(out), "--no-plots"]
            if mode != "pressure":
                cmd += ["--action-mode", mode]
            print(f"{suite} / {mode}: {len(policies)} policies", file=sys.stderr)
            subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
            return out, mode

        with ThreadPoolExecutor(lanes) as pool:
            for out, mode in pool.map(run, RUNS.items()):
                read_results(out, table, mode)
    return table


def differences(record: dict, table: dict) -> list[str]:
    """One line per value of ``record`` that ``table`` lacks or gives otherwise."""
    lines = []
    for key, policies in record.items():
        for policy, scenarios in policies.items():
            for scenario, values in scenarios.items():
                got = table.get(key, {}).get(policy, {}).get(scenario)
                if got is None:
                    lines.append(f"{key} {policy} {scenario}: missing")
                    continue
                for column, value in values.items():
                    if got[column] != value:
                        lines.append(f"{key} {policy} {scenario} {column}: {value} -> "
                                     f"{got[column]}")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--save", type=Path)
    parser.add_argument("--check", type=Path)
    parser.add_argument("--from", dest="folders", nargs="+", type=Path,
                        help="evaluate output folders (named <suite>_<mode>..., the mode "
                             "'valve' where the folder's name has it) instead of running")
    args = parser.parse_args(argv)
    if args.folders:
        table: dict = {}
        for folder in args.folders:
            read_results(folder, table, "valve" if "valve" in folder.name else "pressure")
    else:
        table = evaluate_all()
    n = sum(len(s) for p in table.values() for s in p.values())
    print(f"{n} stops over {len(table)} suite/mode tables", file=sys.stderr)
    if args.save:
        args.save.write_text(json.dumps({"cpu": cpu_name(), "tables": table}, indent=1,
                                        sort_keys=True) + "\n")
    if args.check:
        record = json.loads(args.check.read_text())
        if record["cpu"] != cpu_name():
            print(f"note: the record is of {record['cpu']!r}, this is {cpu_name()!r}: "
                  "the last bits may differ", file=sys.stderr)
        lines = differences(record["tables"], table)
        for line in lines[:50]:
            print(line)
        print(f"{len(lines)} differences" if lines else "the same to the bit")
        return 1 if lines else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
