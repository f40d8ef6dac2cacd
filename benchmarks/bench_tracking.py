"""Tracking figures against issue 4's targets, measured in one run: OTB Girl per tracker
(vs the Viola-Jones-every-frame baseline 0.604 / 0.05) and the real-time pipeline.

    python benchmarks/bench_tracking.py [--seconds 60] [--skip-pipeline]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from app.capture import measure_pipeline
from app.tracking_eval import FrameResult, evaluate, score

GIRL = Path(__file__).resolve().parents[2] / "shared" / "data" / "face_video" / "Girl"
BASELINE = (0.604, 0.05)
TARGET_SUCCESS, TARGET_FPPF = 0.90, 0.05
TARGET_TRACKED, TARGET_P95_MS = 0.99, 33.0


def girl() -> None:
    if not GIRL.is_dir():
        print(f"OTB Girl not found at {GIRL}: skipped")
        return
    sequence, scores, runs = evaluate(GIRL, ["kalman", "lk", "particle"])
    first = next(iter(runs.values()))
    raw = [
        FrameResult(max(r.detections, key=lambda b: b.area) if r.detections else None, ())
        for r in first
    ]
    base = score(sequence, raw, 0.0)
    print(
        f"OTB Girl ({len(sequence.frames)} frames); baseline here {base.success_rate:.3f} / "
        f"{base.fppf:.3f}, issue's {BASELINE[0]} / {BASELINE[1]}"
    )
    print(
        f"{'tracker':9s} {'success':>8s} {'/0.90':>6s} {'fppf':>6s} {'/0.05':>6s} "
        f"{'err px':>7s} {'ms/frame':>9s}"
    )
    for kind, s in scores.items():
        print(
            f"{kind:9s} {s.success_rate:8.3f} {s.success_rate / TARGET_SUCCESS:6.2f} "
            f"{s.fppf:6.3f} {s.fppf / TARGET_FPPF:6.2f} {s.center_error_px:7.1f} "
            f"{s.ms_per_frame:9.1f}"
        )
    met = [
        k for k, s in scores.items() if s.success_rate >= TARGET_SUCCESS and s.fppf <= TARGET_FPPF
    ]
    best = max(scores, key=lambda k: scores[k].success_rate - scores[k].fppf)
    print(f"best: {best}; meeting both targets: {', '.join(met) or 'none'}")


def pipeline(seconds: float) -> None:
    load = os.getloadavg()[0]
    figures = measure_pipeline(seconds=seconds)
    print(
        f"pipeline, {seconds:.0f} s at 30 Hz, 640x480, walking person "
        f"(load average {load:.1f} on {os.cpu_count()} cores)"
    )
    for key, value in figures.items():
        print(f"  {key:20s} {value}")
    print(
        f"  tracked_fraction / {TARGET_TRACKED}: {figures['tracked_fraction'] / TARGET_TRACKED:.2f}"
    )
    print(f"  latency_ms_p95 / {TARGET_P95_MS}: {figures['latency_ms_p95'] / TARGET_P95_MS:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--skip-pipeline", action="store_true")
    args = parser.parse_args()
    girl()
    if not args.skip_pipeline:
        pipeline(args.seconds)


if __name__ == "__main__":
    main()
