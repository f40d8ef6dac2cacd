"""Eva's state chart (thesis fig. 2.2): start, main, response, the activities, end.

Every command arrives as the event `command` with its Intent (None when the
words were no command). `plan` decides what Eva answers and where it goes
after answering; the response state speaks and moves on by eventless
transitions. "learn person X" for someone already known first asks (state confirm)
and only a "yes" learns more of them. The activities (follow_face, learn_person, classify_object,
who_am_i) run as `invoke` threads that any command preempts; one that finishes
by itself answers through response with the sentence it returned.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import replace

from statemachine import State, StateChart

from hardware.protocols import DeviceError, HeadPose
from speech.utterance import Intent
from states.activities import BUILDERS
from states.replies import (
    LOOK_POSES,
    allowed_intents,
    confirmation_reply,
    failure_reply,
    reply_for,
    say,
)
from states.robot import Robot


class EvaChart(StateChart):
    """The behaviour of the head; the class body is the diagram."""

    start = State(initial=True)
    main = State()
    response = State()
    follow_face = State()
    learn_person = State()
    classify_object = State()
    who_am_i = State()
    confirm = State()  # a yes-or-no question is open (learning a known person again)
    end = State(final=True)

    # start: every device answered -> wait for commands; otherwise give up cleanly.
    start.to(main, cond="devices_ready")
    start.to(end)

    # A command is answered from wherever Eva waits or works; it preempts the activity.
    # Words that were no command only get "say that again": the activity goes on.
    command = (
        follow_face.to.itself(internal=True, cond="unheard", on="ask_again")
        | learn_person.to.itself(internal=True, cond="unheard", on="ask_again")
        | classify_object.to.itself(internal=True, cond="unheard", on="ask_again")
        | who_am_i.to.itself(internal=True, cond="unheard", on="ask_again")
        | main.to(response, before="plan")
        | follow_face.to(response, before="plan")
        | learn_person.to(response, before="plan")
        | classify_object.to(response, before="plan")
        | who_am_i.to(response, before="plan")
        | confirm.to(response, before="plan")
    )

    # An activity that finished says its answer; one that failed says why.
    done_invoke_learn_person = learn_person.to(response, before="plan_answer")
    done_invoke_classify_object = classify_object.to(response, before="plan_answer")
    done_invoke_who_am_i = who_am_i.to(response, before="plan_answer")
    error_execution = (
        follow_face.to(response, before="plan_failure")
        | learn_person.to(response, before="plan_failure")
        | classify_object.to(response, before="plan_failure")
        | who_am_i.to(response, before="plan_failure")
    )

    # After answering: leave, start the activity the command asked for, or wait again.
    response.to(end, cond="leaving")
    response.to(follow_face, cond="following")
    response.to(learn_person, cond="learning")
    response.to(classify_object, cond="classifying")
    response.to(who_am_i, cond="identifying")
    response.to(confirm, cond="asking")
    response.to(main)

    def __init__(self, robot: Robot, **kwargs):
        self.robot = robot
        self.visited: list[str] = []
        self.problems: list[str] = []
        self.reply = ""
        self.next_state = "main"
        self.slots: dict[str, str] = {}
        self.question_about = ""  # the person whom a yes would learn again
        self.look_goal: HeadPose | None = None
        self._run = None
        self._frames = None
        self._inside: str | None = None  # the state entered last and not yet left
        self.activity_returned_at: float | None = None
        super().__init__(**kwargs)

    # -- guards -------------------------------------------------------------------------

    def devices_ready(self) -> bool:
        return not self.problems

    def leaving(self) -> bool:
        return self.next_state == "end"

    def following(self) -> bool:
        return self.next_state == "follow_face"

    def learning(self) -> bool:
        return self.next_state == "learn_person"

    def classifying(self) -> bool:
        # "find <object>" is classification at every pose of a scan.
        return self.next_state in ("classify_object", "find_object")

    def identifying(self) -> bool:
        return self.next_state == "who_am_i"

    def asking(self) -> bool:
        return self.next_state == "confirm"

    def unheard(self, intent: Intent | None = None) -> bool:
        return intent is None

    # -- actions ------------------------------------------------------------------------

    def plan(self, intent: Intent | None = None, text: str = "") -> None:
        """Choose the answer and the next state for a command (None: not understood)."""
        last, language = self.reply or None, self.robot.language
        people = self.robot.people
        if intent is not None and "person" in intent.slots:
            # A known person keeps the stored spelling of their name ("anna" -> "Anna");
            # a new one heard in lower case (as recognisers write) gets capitals.
            person = intent.slots["person"]
            stored = people.known_as(person) if people is not None else None
            person = stored or (person.title() if person.islower() else person)
            intent = replace(intent, slots={**intent.slots, "person": person})
        self.slots = dict(intent.slots) if intent is not None else {}
        if self.confirm.is_active:
            person = self.question_about
            self.reply, self.next_state = confirmation_reply(intent, person, language, last)
            if self.next_state == "learn_person":
                self.slots = {"person": person}
        else:
            knows = people.knows if people is not None else (lambda name: False)
            self.reply, self.next_state = reply_for(intent, self.busy, language, last, knows)
            if self.next_state == "confirm":
                self.question_about = self.slots["person"]
            if self.next_state == "learn_person" and people is not None:
                self._refuse_a_bad_new_name(self.slots.get("person", ""))
        self.look_goal = None
        if intent is not None and intent.name in ("look", "sleep"):
            self.look_goal = LOOK_POSES[intent.slots.get("direction", intent.name)]

    def _refuse_a_bad_new_name(self, name: str) -> None:
        """A name the database would refuse is refused now, before "Please look at me,
        R2D2." and the whole time of looking (the activity checks it again)."""
        refused = self.robot.people.refusal(name) if name else None
        if refused is not None:
            self.reply = say(self.robot.language, "bad_name", error=refused)
            self.next_state = "main"

    def ask_again(self) -> None:
        self.reply = say(self.robot.language, "not_understood")
        self.robot.speaker.say(self.reply)

    def plan_answer(self, data: str | None = None) -> None:
        self.reply, self.next_state, self.look_goal = data or "", "main", None

    def plan_failure(self, error: Exception | None = None) -> None:
        self.problems.append(str(error))
        self.reply, self.next_state = failure_reply(error, self.robot.language), "main"
        self.look_goal = None

    def on_enter_state(self, target: State) -> None:
        if target.id == self._inside:
            # An internal self-transition ("say that again" while an activity runs): the
            # library enters the state again without leaving it. A new subscription here
            # closed the running activity's frames, and learning or "what is this" failed.
            return
        self._inside = target.id
        self.visited.append(target.id)
        if target.id in BUILDERS:
            # Subscribe here, in the transition, so the activity's thread misses no frame.
            self._frames = self.robot.frames.subscribe()
            self._run = BUILDERS[target.id](self.robot, self._frames, self.slots)
            self.activity_returned_at = None

    def on_exit_state(self, source: State) -> None:
        self._inside = None
        # Closing here, not when the activity returns, keeps the lockstep world waiting
        # until the chart has taken the activity's answer.
        if source.id in BUILDERS and self._frames is not None:
            self._frames.close()

    def on_enter_start(self) -> None:
        self.problems = self.robot.check()

    def on_enter_response(self) -> None:
        if self.reply:
            self.robot.speaker.say(self.reply)
        if self.look_goal is not None:
            try:
                self.robot.head.move_to(self.look_goal)
            except DeviceError as err:
                self.problems.append(str(err))

    def on_invoke_follow_face(self, ctx) -> None:
        return self._activity(ctx)

    def on_invoke_learn_person(self, ctx) -> str | None:
        return self._activity(ctx)

    def on_invoke_classify_object(self, ctx) -> str | None:
        return self._activity(ctx)

    def on_invoke_who_am_i(self, ctx) -> str | None:
        return self._activity(ctx)

    def _activity(self, ctx) -> str | None:
        run = self._run
        try:
            return run(ctx.cancelled)
        finally:
            self.activity_returned_at = time.perf_counter()

    def _activity_states(self) -> list[State]:
        return [self.follow_face, self.learn_person, self.classify_object, self.who_am_i]

    def on_enter_end(self) -> None:
        self.problems.extend(self.robot.park_and_release())

    # -- for callers ----------------------------------------------------------------------

    @property
    def state_id(self) -> str:
        return next(iter(self.configuration)).id if self.configuration else "end"

    def listening_for(self, intents: Iterable[str]) -> frozenset[str]:
        """Which of a language's `intents` may be said now (the recogniser's grammar)."""
        return allowed_intents(intents, asking=self.confirm.is_active)

    @property
    def busy(self) -> bool:
        """An activity is running (a command now preempts it)."""
        return any(state.is_active for state in self._activity_states())
