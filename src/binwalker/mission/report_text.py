"""Plain-text forms of the mission reports (what `binwalker run`, `demo` and `benchmark` print
without `--json`)."""

from __future__ import annotations

from typing import Any


def run_summary(report: dict[str, Any]) -> str:
    """A scenario report (`run.run_scenario`): the outcome line, notes, one line per item."""
    lines = [
        f"scenario {report['scenario']}: collected {report['collected']}/{report['total']}, "
        f"unloaded {report['unloaded']}, falls {report['falls']} "
        f"(stood up {report['stand_ups']} times), "
        f"sim {report['sim_time_s']} s, wall {report['wall_time_s']} s, "
        f"final state {report['final_state']}",
        f"area {report['area_m2']} m^2, coverage {report['coverage']} of its free ground, "
        f"items outside it {report['items_outside_area']}",
    ]
    if report.get("abort_reason"):
        lines.append(f"aborted: {report['abort_reason']}")
    for note in report["notes"]:
        lines.append(f"note: {note}")
    for k, it in enumerate(report["items"]):
        lines.append(
            f"  item {k} {it['type']}: collected={it['collected']} unloaded={it['unloaded']} "
            f"attempts={it['attempts']} cycle_time_s={it['cycle_time_s']} failure={it['failure']}"
        )
    return "\n".join(lines)


def benchmark_summary(result: dict[str, Any]) -> str:
    """A benchmark result (`benchmark.benchmark`): one line per suite and its notes."""
    lines = []
    for name, r in result.items():
        lines.append(
            f"{name}: items_success_rate={r['items_success_rate']} "
            f"cycle_time_s_mean={r['cycle_time_s_mean']} coverage_mean={r['coverage_mean']} "
            f"scenarios={r['scenarios']}"
        )
        lines += [f"  note: {note}" for note in r["notes"]]
    return "\n".join(lines)
