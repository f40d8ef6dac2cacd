"""Eva's state chart (thesis fig. 2.2): start, main, response, follow_face, end.

Every command arrives as the event `command` with its Intent (None when the
words were no command). `plan` decides what Eva answers and where it goes
after answering; the response state speaks and moves on by eventless
transitions. learn_person and classify_object join beside follow_face as
further activities that `command` preempts (issues 3 and 5).
"""

from __future__ import annotations

import time

from statemachine import State, StateChart

from hardware.protocols import DeviceError, HeadPose
from speech.utterance import Intent
from states.follow_face import FollowFace
from states.replies import LOOK_POSES, failure_reply, reply_for
from states.robot import Robot


class EvaChart(StateChart):
    """The behaviour of the head; the class body is the diagram."""

    start = State(initial=True)
    main = State()
    response = State()
    follow_face = State()
    end = State(final=True)

    # start: every device answered -> wait for commands; otherwise give up cleanly.
    start.to(main, cond="devices_ready")
    start.to(end)

    # A command is answered from wherever Eva waits or works; it preempts the activity.
    command = main.to(response, before="plan") | follow_face.to(response, before="plan")

    # An activity that fails (a device stopped answering) says why and waits again.
    error_execution = follow_face.to(response, before="plan_failure")

    # After answering: leave, start the activity the command asked for, or wait again.
    response.to(end, cond="leaving")
    response.to(follow_face, cond="following")
    response.to(main)

    def __init__(self, robot: Robot, **kwargs):
        self.robot = robot
        self.visited: list[str] = []
        self.problems: list[str] = []
        self.reply = ""
        self.next_state = "main"
        self.look_goal: HeadPose | None = None
        self.activity: FollowFace | None = None
        self.activity_returned_at: float | None = None
        super().__init__(**kwargs)

    # -- guards -------------------------------------------------------------------------

    def devices_ready(self) -> bool:
        return not self.problems

    def leaving(self) -> bool:
        return self.next_state == "end"

    def following(self) -> bool:
        return self.next_state == "follow_face"

    # -- actions ------------------------------------------------------------------------

    def plan(self, intent: Intent | None = None, text: str = "") -> None:
        """Choose the answer and the next state for a command (None: not understood)."""
        was_following = self.follow_face.is_active
        self.reply, self.next_state = reply_for(intent, was_following)
        self.look_goal = None
        if intent is not None and intent.name in ("look", "sleep"):
            self.look_goal = LOOK_POSES[intent.slots.get("direction", intent.name)]

    def plan_failure(self, error: Exception | None = None) -> None:
        self.problems.append(str(error))
        self.reply, self.next_state = failure_reply(error), "main"
        self.look_goal = None

    def on_enter_state(self, target: State) -> None:
        self.visited.append(target.id)

    def on_enter_start(self) -> None:
        self.problems = self.robot.check()

    def on_enter_response(self) -> None:
        self.robot.speaker.say(self.reply)
        if self.look_goal is not None:
            try:
                self.robot.head.move_to(self.look_goal)
            except DeviceError as err:
                self.problems.append(str(err))

    def on_enter_follow_face(self) -> None:
        # Subscribe here, in the transition, so the activity's thread misses no frame.
        self.activity = FollowFace(
            head=self.robot.head,
            geometry=self.robot.geometry,
            detector=self.robot.detector,
            frames=self.robot.frames.subscribe(),
            settings=self.robot.follow,
            on_step=self.robot.on_follow_step,
        )
        self.activity_returned_at = None

    def on_invoke_follow_face(self, ctx) -> None:
        activity = self.activity
        try:
            activity.run(ctx.cancelled)
        finally:
            self.activity_returned_at = time.perf_counter()

    def on_exit_follow_face(self) -> None:
        if self.activity is not None:
            self.activity.frames.close()

    def on_enter_end(self) -> None:
        self.problems.extend(self.robot.park_and_release())

    # -- for callers ----------------------------------------------------------------------

    @property
    def state_id(self) -> str:
        return next(iter(self.configuration)).id if self.configuration else "end"
