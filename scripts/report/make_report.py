#!/usr/bin/env python3
"""Regenerates the paper's results with the PHHS FMU and writes them as a report.

    python scripts/report/make_report.py --fmu target/fmu/phhs.fmu --out target/report [--quick]

Every number in the report comes from this run, except the paper's own values
(scripts/report/paper.py), which the report labels as the paper's. `--quick` is
the short variant CI runs: a coarser master step on the bench and a short
segment of each cycle.
"""

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench  # noqa: E402
import fmu_session  # noqa: E402
import report_bench  # noqa: E402
import report_vehicle  # noqa: E402
import ambiguities  # noqa: E402
import summary  # noqa: E402
from document import Document  # noqa: E402

REPO_ROOT = HERE.parent.parent

# Bench master step: 1 ms in the full report; the quick variant uses 10 ms, which
# the full report shows changes the final pressure by far less than a pascal.
FULL_BENCH_STEP_S = 1e-3
QUICK_BENCH_STEP_S = 1e-2
QUICK_CYCLE_STAGES = 120


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmu", required=True, type=Path, help="path of phhs.fmu")
    parser.add_argument("--out", required=True, type=Path, help="report directory (created)")
    parser.add_argument("--quick", action="store_true", help="short variant for CI")
    parser.add_argument("--dp-json", type=Path, action="append", default=[],
                        help="a `cargo xtask dp --json` result to draw the DP decisions from (repeatable)")
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    started = time.monotonic()
    out = args.out
    (out / "figures").mkdir(parents=True, exist_ok=True)
    quick = args.quick
    with fmu_session.ExtractedFmu(args.fmu) as fmu:
        doc = Document("PHHS FMU against the paper: bench and vehicle results")
        results = {"quick": quick, "fmu": report_bench.display_path(args.fmu), "guid": fmu.description.guid}
        report_bench.introduction(doc, fmu, quick)
        summary_at = len(doc.blocks)
        step_s = QUICK_BENCH_STEP_S if quick else FULL_BENCH_STEP_S
        study = bench.bench_study(fmu, step_s, coarse_step_s=None if quick else QUICK_BENCH_STEP_S)
        results["bench"] = report_bench.write(doc, study, out)
        stages = None if not quick else QUICK_CYCLE_STAGES
        results["vehicle"] = report_vehicle.write(doc, fmu, REPO_ROOT, out, stages, args.dp_json)
        ambiguities.write(doc, results)
        report_bench.reproduction(doc, quick, args.dp_json)
        doc.splice(summary_at, summary.document(results))
    (out / "index.md").write_text(doc.markdown())
    (out / "index.html").write_text(doc.html())
    (out / "results.json").write_text(json.dumps(results, indent=2, sort_keys=True))
    print(f"report written to {out / 'index.md'} ({time.monotonic() - started:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
