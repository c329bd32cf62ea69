"""Fault injection behind the existing interfaces, configured per run and seeded.

Every injector wraps one interface and changes nothing when its faults are off (an all-zero
:class:`FaultConfig` is an exact pass-through). Each takes its own ``numpy`` Generator, and
all write to one :class:`FaultLog` whose kinds are the :class:`FaultConfig` field names
(plus ``"stop"``).

=========================== ======================= ==================================
kind                        injector                how
=========================== ======================= ==================================
``gaze_dropout``            :class:`FaultyGaze`     samples lost in bursts (a fraction
                                                    of the time, mean ``gaze_burst_s``)
``blink_storm``             :class:`FaultyGaze`     Poisson blinks, 0.15 s without gaze
``gaze_noise_deg``          :class:`FaultyGaze`     Gaussian angular noise per sample
``gaze_offset_deg``         :class:`FaultyGaze`     constant calibration offset
``detector_miss``           :class:`FaultyEgo`      an ellipse dropped for one frame
``detector_false_positive`` :class:`FaultyEgo`      a ``phantom_<k>`` ellipse for a frame
``detector_label_swap``     :class:`FaultyEgo`      two objects' ellipses exchanged
``track_switch``            :class:`FaultyEgo`      an object re-tracked as ``<id>~<n>``
                                                    for a stretch of frames
``word_substitution``       :class:`FaultyDialogue` a heard word replaced by a sound-alike
``wrong_yes``               :class:`FaultyDialogue` a "no" heard as "yes"
``stop``                    :class:`StopInjector`   "stop" at given ticks, at random, or
                            (``FaultyDialogue``     when a predicate on the session holds
                            ``.inject``)
``ik_failure``              :class:`FaultyRobot`    a ``move_to`` goal fails at once
``joint_limit``             :class:`FaultyRobot`    a ``move_to`` goal fails at once
``slip``                    :class:`WorldFaults`    the held object loses its friction
                                                    mid-transport and falls (MuJoCo)
``user_moves_object``       :class:`WorldFaults`    a resting object teleported at rest
                                                    to a free spot nearby, mid-task
``unreachable_target``      :func:`make_unreachable` the target starts at the table's far
                                                    corner, beyond the arm's reach
=========================== ======================= ==================================

The system's documented reactions (each tested in ``tests/test_faults.py`` and
``tests/test_recovery.py``, counted by ``glance-say bench faults``):

- gaze and detector faults: sticky-glance and the dwell leaves ride them out; a track that
  appears (a switch, an object back in view) is aligned again at once
  (:class:`~glance_say_bt.trees.perception.AlignViews`);
- a garbled command: the robot asks (an unknown word, a command naming one object twice,
  a missing object) and reads the answer, or a repetition of the command, into it; after
  two unanswered or unclear questions it gives up and says so;
- a wrong "yes": the robot acts on the offer (why "stop" must always be heard);
- a goal the robot cannot reach, an IK failure or a joint limit: the primitive fails with
  the robot's reason, which the user hears; hand emptied, arm home;
- a slip: a leaf that started holding an object fails the tick it sits 2 cm from where it
  sat in the hand, the plan re-expands (pick it up again, where it fell); after a done
  pick, a slip on the way home is said and the command run again (``KeepGoal``, two
  tries); then the stated reason;
- a moved object: a leaf whose goal depends on an object (the pre-grasp, the approach,
  the place or pour target) fails the tick it has moved 3 cm, the plan re-expands from the
  scene as it is now;
- "stop": the arm brakes within the tick, sets down what it holds on a support, goes home.

Wiring, for a twin run: wrap the robot in ``twin.ctx`` (``PrimitiveContext(FaultyRobot(
twin.robot, ...), twin.scene, twin.clock, twin.settings)``), the dialogue, ego and gaze
sources, pass them to ``Session.create``, and append ``WorldFaults`` and ``StopInjector``
to ``session.on_tick``.
"""

from glance_say_bt.faults.config import FAULT_KINDS, PRESETS, FaultConfig
from glance_say_bt.faults.ego import FaultyEgo
from glance_say_bt.faults.gaze import BLINK_DURATION_S, FaultyGaze, px_per_deg
from glance_say_bt.faults.log import FaultEvent, FaultLog
from glance_say_bt.faults.robot import FaultyRobot
from glance_say_bt.faults.speech import CONFUSIONS, FaultyDialogue
from glance_say_bt.faults.stops import StopInjector, running_leaf_names, running_names
from glance_say_bt.faults.wiring import FaultyInputs, faulty_inputs
from glance_say_bt.faults.world import (
    WorldFaults,
    make_unreachable,
    maybe_make_unreachable,
    movable_objects,
    move_resting_object,
)

__all__ = [
    "BLINK_DURATION_S",
    "CONFUSIONS",
    "FAULT_KINDS",
    "PRESETS",
    "FaultConfig",
    "FaultEvent",
    "FaultLog",
    "FaultyDialogue",
    "FaultyEgo",
    "FaultyGaze",
    "FaultyInputs",
    "FaultyRobot",
    "StopInjector",
    "WorldFaults",
    "faulty_inputs",
    "make_unreachable",
    "maybe_make_unreachable",
    "movable_objects",
    "move_resting_object",
    "px_per_deg",
    "running_leaf_names",
    "running_names",
]
