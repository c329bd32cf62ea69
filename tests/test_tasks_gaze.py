"""The gaze-dependent suites (s3_gaze, s4_gaze): look-alikes on every table, and no step whose
words alone say which object is meant; the named suites stay as they were."""

from __future__ import annotations

import pytest

from glance_say_bt.harness.task_runner import step_goal
from glance_say_bt.harness.task_user import destination_word
from glance_say_bt.harness.tasks import Step, Task, load_tasks

POINTING = {"this", "that", "there", "here"}


def _label(task: Task, obj: str) -> str:
    return task.scene_spec(0).object(obj).cls.name.replace("_", " ")


def _needs_the_glance(task: Task, step: Step) -> bool:
    """A pointing word, or a class name said of which the table holds several."""
    words = {w.strip(".,?!") for w in step.say.lower().split()}
    if words & POINTING:
        return True
    spec = task.scene_spec(0)
    labels = [o.cls.name.replace("_", " ") for o in spec.objects]
    for obj in step_goal(step).objects:
        if obj == "table":
            continue
        label = _label(task, obj)
        if label in step.say and labels.count(label) >= 2:
            return True
    return False


@pytest.mark.parametrize("name", ["s3_gaze", "s4_gaze"])
def test_no_gaze_step_is_decided_by_its_words(name: str) -> None:
    suite = load_tasks(name)
    assert len(suite.tasks) >= 5
    for task in suite.tasks:
        spec = task.scene_spec(0)
        classes = [o.cls.name for o in spec.objects]
        assert any(classes.count(c) >= 2 for c in classes), task.id  # look-alikes present
        for step in task.steps:
            assert _needs_the_glance(task, step), (task.id, step.say)


def test_the_named_suites_name_their_objects() -> None:
    # the "named" variant: most steps are decided by their words (unique classes named)
    for name in ("s3", "s4"):
        suite = load_tasks(name)
        steps = [(t, s) for t in suite.tasks for s in t.steps]
        named = [s for t, s in steps if not _needs_the_glance(t, s)]
        assert len(named) >= len(steps) // 2, name


def test_the_gaze_suites_say_the_papers_pointing_commands() -> None:
    said = {s.say for n in ("s3_gaze", "s4_gaze") for t in load_tasks(n).tasks for s in t.steps}
    assert {"put this there", "pick that one up", "pour it into that bowl"} <= said


def test_the_eyes_go_to_the_destination_for_the_words_that_name_it() -> None:
    assert destination_word("put this there") == 2
    assert destination_word("pour this cup into that bowl") == 4
    assert destination_word("swap this cup and that block") == 4
    assert destination_word("pick that one up") == 0
