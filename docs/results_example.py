#!/usr/bin/env python3
"""Load a finished run's results folder with the standard library only (docs/RESULTS.md).

    python3 docs/results_example.py runs/ch4-ex1-proposed-2026-12-25T10-00-00Z

prints the run's header, each vessel's final state by the model's names and units, the
controller kind's metrics, and the agents' solve times; `tests/tests/results_schema.rs` runs it
against a real run and checks what it prints.
"""

import csv
import json
import statistics
import sys
from pathlib import Path

SCHEMA_VERSION = 1


def load_summary(run: Path) -> dict:
    summary = json.loads((run / "summary.json").read_text())
    version = summary.get("schema_version")
    if version != SCHEMA_VERSION:
        sys.exit(f"{run}/summary.json: schema_version {version}, this script reads {SCHEMA_VERSION}")
    return summary


def final_states(run: Path, states: list) -> dict:
    """The last row of each vessel in trajectories.csv: {vessel: {state name: value}}."""
    last = {}
    with open(run / "trajectories.csv", newline="") as file:
        for row in csv.DictReader(file):
            last[int(row["vessel"])] = {s["name"]: float(row[s["name"]]) for s in states}
    return last


def solve_times(run: Path) -> list:
    """Every triggered step's solve time in agents.csv, in microseconds."""
    with open(run / "agents.csv", newline="") as file:
        return [int(row["solve_time_us"]) for row in csv.DictReader(file) if row["triggered"] == "true"]


def main() -> None:
    run = Path(sys.argv[1])
    summary = load_summary(run)
    model, controller = summary["model"], summary["controller"]
    print(f"run {summary['scenario']} seed {summary['seed']}: {summary['ticks']} ticks, "
          f"completed {summary['completed']}, model {model['kind']}, controller {controller['kind']}")
    units = {s["name"]: s["unit"] for s in model["states"]}
    for vessel, state in sorted(final_states(run, model["states"]).items()):
        values = ", ".join(f"{name} = {value:.6g} {units[name]}" for name, value in state.items())
        print(f"vessel {vessel} final: {values}")
    for key, value in sorted(controller["metrics"].items()):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            print(f"metric {key} = {value:.6g}")
    times = solve_times(run)
    if times:
        print(f"solve time median {statistics.median(times):.0f} us over {len(times)} steps")


if __name__ == "__main__":
    main()
