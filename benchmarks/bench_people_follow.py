"""Following people with depth, measured in whole simulated sessions over seeds (issue 13):
from a start facing only a poster, does the head ever aim at the poster; when the followed
person turns round for 3 s, how long is she kept and is she the same person after; with
follow.depth on and off, in one run.

    python benchmarks/bench_people_follow.py [--seeds 0 1 2]

Each session's figures are its report's `people` (app/report.py PeopleMeter, measured
against the world's truth): the demo world ("follow me" as the head faces the poster, the
person comes in and turns round) and the turn world (Anna is learnt alone, then "follow
Anna" with a stranger beside her while she turns).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import tempfile
import time
from pathlib import Path

from app.config import Config, set_value
from app.runner import RunOptions, run_session

SESSIONS = {
    "demo": "0.5 follow me\n20 goodbye\n",
    "turn": "0.5 learn person Anna\n9 follow Anna\n18 goodbye\n",
}


def session(world: str, seed: int, depth: bool, data: str) -> dict:
    """The report of one simulated session; its chatter (what Eva says, the object model's
    progress) is not printed. `data`: the data directory, for the object model trained once;
    each session learns its people into a face database of its own."""
    with tempfile.TemporaryDirectory(prefix="eva-bench-") as folder:
        commands = Path(folder) / "commands.txt"
        commands.write_text(SESSIONS[world], encoding="utf-8")
        config = Config()
        for key, value in {
            "speaker.kind": "transcript",
            "objects.depth": "sim",
            "sim.scenario": world,
            "sim.seed": seed,
            "follow.depth": depth,
        }.items():
            set_value(config, key, value)
        options = RunOptions(simulated=True, commands=str(commands), data_dir=data)
        options.faces_dir = f"{folder}/faces"
        quiet = io.StringIO()
        with contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(quiet):
            code, report = run_session(config, options)
    if code != 0:
        raise SystemExit(f"{world} seed {seed}: the session failed: {report['problems']}")
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    print("world  seed  depth  poster frames  turned s  kept s  same after  lost said  wall s")
    with tempfile.TemporaryDirectory(prefix="eva-bench-data-") as data:
        for world, seed, depth in itertools.product(SESSIONS, args.seeds, (True, False)):
            start = time.perf_counter()
            report = session(world, seed, depth, data)
            people = report["people"]
            turns = people["turns"] or [  # the person was not followed when she turned
                {"turned_s": float("nan"), "kept_s": 0.0, "same_person_after": False}
            ]
            lost = sum(line.startswith("I have lost") for line in report["transcript"])
            for turn in turns:
                print(
                    f"{world:5s}  {seed:4d}  {'on' if depth else 'off':5s}  "
                    f"{people['poster_frames']:13d}  {turn['turned_s']:8.2f}  "
                    f"{turn['kept_s']:6.2f}  {str(turn['same_person_after']):10s}  "
                    f"{lost:9d}  {time.perf_counter() - start:6.1f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
