"""`eva eval tracking` (OTB-style sequences) and `eva bench pipeline` (the real-time loop)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.cli import Commands, add_common
from app.json_out import strict_json

# perception.multi_tracker's TRACKERS, written out so that building the parser imports no
# OpenCV or SciPy; tests/test_cli.py checks they agree.
TRACKERS = ("kalman", "lk", "particle")


def register(cli: Commands) -> None:
    tracking = cli.eval.add_parser("tracking", help="face following on an OTB-style sequence")
    tracking.add_argument(
        "--sequence",
        required=True,
        metavar="DIR",
        help="folder with img/*.jpg and groundtruth_rect.txt",
    )
    tracking.add_argument(
        "--tracker", choices=(*TRACKERS, "all"), default="all", help="which tracker (default all)"
    )
    tracking.add_argument("--json", metavar="OUT", help="write the scores as JSON")
    tracking.add_argument("--plot", metavar="OUT.png", help="plot x and y over time")
    add_common(tracking)
    tracking.set_defaults(handler=_eval_tracking)

    pipeline = cli.bench.add_parser("pipeline", help="the follow loop at 30 Hz in real time")
    pipeline.add_argument("--seconds", type=float, default=60.0, help="length of the run (60)")
    pipeline.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    pipeline.add_argument(
        "--speech",
        action="store_true",
        help="run again with a spoken command decoded (Whisper) every 2 s alongside",
    )
    pipeline.add_argument(
        "--speech-wav", metavar="FILE", help="the command to decode (default: espeak-ng's)"
    )
    pipeline.add_argument(
        "--ros",
        action="store_true",
        help="run again with the ROS 2 interface publishing, and another process receiving",
    )
    pipeline.add_argument(
        "--depth",
        action="store_true",
        help="run again with follow.depth on: the depth camera's people every 6th frame",
    )
    add_common(pipeline)
    pipeline.set_defaults(handler=_bench_pipeline)


def _eval_tracking(args: argparse.Namespace) -> int:
    from app.progress import TerminalBar
    from app.tracking_eval import evaluate, plot

    kinds = list(TRACKERS) if args.tracker == "all" else [args.tracker]
    bar = TerminalBar(f"tracking {args.sequence}", unit="tracker")
    try:
        sequence, scores, runs = evaluate(args.sequence, kinds, progress=bar)
    finally:
        bar.finish()
    report = {"trackers": {kind: score.as_dict() for kind, score in scores.items()}}
    for kind, score in scores.items():
        error = report["trackers"][kind]["center_error_px"]  # None: no frame was tracked
        print(
            f"{kind:9s} success_rate {score.success_rate:.3f}  fppf {score.fppf:.3f}  "
            f"centre error {'-' if error is None else f'{error:.1f}'} px  "
            f"{score.ms_per_frame:.1f} ms/frame"
        )
    if args.json:
        Path(args.json).write_text(strict_json(report, indent=2) + "\n")
    if args.plot:
        plot(sequence, runs, args.plot)
    return 0


def _bench_pipeline(args: argparse.Namespace) -> int:
    from app.capture import measure_pipeline

    if args.seconds <= 0:
        raise ValueError(f"--seconds must be > 0, got {args.seconds}")
    load = None
    if args.speech:  # the command and the model first: a bad --speech-wav fails at once
        from app.speech_load import DecodeEvery, command_audio
        from speech.engines import EngineError

        try:
            load = DecodeEvery(command_audio(args.speech_wav), every_s=2.0)
        except EngineError as error:
            print(f"eva: {error}", file=sys.stderr)
            return 2
    if args.ros:
        from app.ros import require_dds

        require_dds()  # before the first run: without cyclonedds, say so at once
    figures = measure_pipeline(seconds=args.seconds)
    if load is not None or args.ros or args.depth:
        figures = {"alone": figures}
    if args.depth:
        figures["with_depth"] = measure_pipeline(args.seconds, depth=True)
    if load is not None:
        figures["with_speech"] = measure_pipeline(args.seconds, alongside=load)
    if args.ros:
        from app.ros.load import RosTraffic

        # made after the run alone, which its idle interface and listener would share
        with RosTraffic() as traffic:
            figures["with_ros"] = measure_pipeline(args.seconds, alongside=traffic)
    text = strict_json(figures, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0
