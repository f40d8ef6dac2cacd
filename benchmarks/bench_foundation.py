"""Foundation figures, measured in one run: the demo against its targets, the thesis's
Kalman noise against Eva's, and stop-to-halt latency over many preemptions.

    python benchmarks/bench_foundation.py [--seeds 3] [--preemptions 30]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import time

from app.config import load_config, set_value
from app.demo import demo_schedule
from app.devices import build
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from speech.command_file import TimedCommand
from speech.commands import english


def simulated(overrides: dict, schedule) -> tuple[SimulatedSession, float]:
    config = load_config(None)
    set_value(config, "speaker.kind", "transcript")
    for key, value in overrides.items():
        set_value(config, key, value)
    built = build(config, simulated=True)
    session = SimulatedSession(built.robot, built.world, english(), schedule)
    started = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        session.run()
    return session, time.perf_counter() - started


def demo_figures(seeds: int) -> None:
    print("demo script, walk scenario (person leaves the head's reach and comes back)")
    print(f"{'seed':>4} {'Q':>8} {'centred':>8} {'error px':>9} {'reacq':>6} {'wall s':>7}")
    ratios = []
    for seed in range(seeds):
        results = {}
        for label, q in (("thesis", (0.01, 0.01)), ("eva", (4.0, 2500.0))):
            session, wall = simulated(
                {"sim.seed": seed, "follow.q_position": q[0], "follow.q_velocity": q[1]},
                demo_schedule(),
            )
            s = session.meter.summary()
            results[label] = s["centred_fraction"] or 0.0  # None: the face was never in reach
            error = "-" if s["mean_error_px"] is None else f"{s['mean_error_px']:.1f}"
            print(
                f"{seed:>4} {label:>8} {results[label]:>8.3f} {error:>9}"
                f" {s['reacquired']!s:>6} {wall:>7.1f}"
            )
            if label == "eva":
                print(f"       demo wall time / 120 s target: {wall / 120:.2f}")
        ratios.append(results["eva"] / max(results["thesis"], 1e-9))
    print(f"centred_fraction eva / thesis Q: {statistics.mean(ratios):.2f} (mean over seeds)")
    print("target centred_fraction >= 0.9")


def preemption_figures(count: int) -> None:
    commands = []
    for i in range(count):
        commands += [TimedCommand(1.0 + i, "follow me", 0), TimedCommand(1.5 + i, "stop", 0)]
    commands.append(TimedCommand(count + 1.5, "goodbye", 0))
    session, _ = simulated({}, CommandSchedule(commands))
    ms = sorted(session.log.preempt_ms)
    p95 = ms[min(len(ms) - 1, int(0.95 * len(ms)))]
    print(f"\nstop -> follow activity returned, {len(ms)} preemptions (wall ms)")
    print(f"p50 {statistics.median(ms):.2f}  p95 {p95:.2f}  max {ms[-1]:.2f}")
    print(f"max / 100 ms target: {ms[-1] / 100:.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--preemptions", type=int, default=30)
    args = parser.parse_args()
    demo_figures(args.seeds)
    preemption_figures(args.preemptions)


if __name__ == "__main__":
    main()
