"""Blackboard keys of the root tree, with the types they hold.

Every behaviour reads and writes through a py_trees blackboard client that registers the
keys it uses, so the blackboard view of the tree (``py_trees.display``) documents the data
flow. The world's backends (robot, scene graph, dialogue, sources) are injected into
constructors instead: they are not data.
"""

from __future__ import annotations

EGO_OBJECTS = "/perception/ego_objects"  # dict[str, Ellipse]: objects in the user's view
GAZE = "/perception/gaze"  # tuple[float, float] | None: the latest gaze sample, px
GAZE_FRESH = "/perception/gaze_fresh"  # bool: GAZE was sampled on this tick
HEAD_POSE = "/perception/head_pose"  # Pose | None: world_T_camera of the last ego frame
OBJECT_RANGES = "/perception/object_ranges_m"  # dict[str, float]: eye-to-object distances
TRACK_OBJECTS = "/perception/track_objects"  # dict[str, str]: ego track key -> object id
ALIGNMENT = "/perception/alignment"  # AlignmentResult | None: the last view alignment
CONFIDENCE = "/intent/confidence"  # dict[str, float]: sticky-glance confidence per object
INTENTS = "/intent/intents"  # set[str]: objects with confidence >= c_min
RANKED = "/intent/ranked"  # tuple[str, ...]: intents by confidence, then recent ones
TARGET = "/intent/target"  # str | None: the committed target
HISTORY = "/intent/history"  # IntentHistory: recent snapshots, for words said a moment ago
RESET_INTENT = "/intent/reset_requested"  # bool: clear confidences on the next tick
UTTERANCE = "/dialogue/utterance"  # Utterance | None: heard this tick, not yet consumed
STOP = "/dialogue/stop_requested"  # bool: a "stop" was heard; cleared by the stop branch
COMMAND = "/task/command"  # CommandMatch | None: the command being worked on
CANDIDATES = "/task/candidates"  # tuple[str, ...]: objects to offer, best first
CANDIDATE = "/task/candidate"  # str | None: the object the arm is offering now
OUTCOME = "/task/outcome"  # str: how the last interaction ended (done, declined, ...)
GUI = "/frontend/gui"  # GuiState | None: what a front-end shows the user (gaze buttons)

ALL_KEYS = (
    EGO_OBJECTS,
    GAZE,
    HEAD_POSE,
    OBJECT_RANGES,
    TRACK_OBJECTS,
    ALIGNMENT,
    CONFIDENCE,
    INTENTS,
    RANKED,
    TARGET,
    HISTORY,
    RESET_INTENT,
    UTTERANCE,
    STOP,
    COMMAND,
    CANDIDATES,
    CANDIDATE,
    OUTCOME,
    GUI,
)
