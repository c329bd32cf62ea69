"""What to inject in one run, and how often: one frozen, validated parameter object.

Why one object: a fault run is reproducible from ``(FaultConfig, seed)`` alone, so the
benchmark can write the config next to its numbers and anyone can replay a run. Every rate
is per the unit its field names (sample, frame, word, carry, goal, run); 0 switches a fault
off, and an all-zero config makes every injector an exact pass-through.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

MAX_GAZE_DROPOUT = 0.3  # the "gaze dropout bursts (up to 30 %)"
MAX_GAZE_NOISE_DEG = 2.0  # ... "and noise (up to 2°)"
MAX_GAZE_OFFSET_DEG = 10.0  # a calibration that is off by more is no calibration
MAX_GAZE_BURST_S = 5.0
MAX_BLINK_RATE_HZ = 5.0
BLINK_STORM_HZ = 1.0  # ``blink_storm=True``: one blink a second (people at rest: ~0.25 Hz)

#: fields that are probabilities in [0, 1]
PROBABILITY_FIELDS: tuple[str, ...] = (
    "detector_miss",
    "detector_false_positive",
    "detector_label_swap",
    "track_switch",
    "word_substitution",
    "wrong_yes",
    "slip",
    "user_moves_object",
    "unreachable_target",
    "ik_failure",
    "joint_limit",
)


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"FaultConfig.{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"FaultConfig.{name} must be finite, got {value!r}")
    return value


def _in_range(name: str, value: Any, lo: float, hi: float) -> None:
    v = _number(name, value)
    if not lo <= v <= hi:
        raise ValueError(f"FaultConfig.{name} must be in [{lo:g}, {hi:g}], got {value!r}")


@dataclass(frozen=True)
class FaultConfig:
    """Fault rates for one run (all off by default). Units are in the field comments."""

    # --- gaze (glance_say_bt.faults.gaze) ---------------------------------------------------
    gaze_dropout: float = 0.0  # fraction of gaze time lost, in bursts; 0..0.3
    gaze_burst_s: float = 0.3  # mean length of a dropout burst (exponential), s
    gaze_noise_deg: float = 0.0  # σ of per-sample angular noise per axis, degrees; 0..2
    gaze_offset_deg: tuple[float, float] = (0.0, 0.0)  # calibration offset (yaw right, pitch up)
    blink_storm: bool | float = False  # blinks per second (True: BLINK_STORM_HZ); 0..5
    # --- detector and tracker (faults.ego), per frame --------------------------------------
    detector_miss: float = 0.0  # per object per frame: its ellipse is dropped
    detector_false_positive: float = 0.0  # per frame: a phantom ellipse appears
    detector_label_swap: float = 0.0  # per frame: two objects' ellipses are exchanged
    track_switch: float = 0.0  # per frame: an object gets a new track id for a stretch
    # --- speech (faults.speech) ------------------------------------------------------------
    word_substitution: float = 0.0  # per heard word: replaced by a plausible wrong one
    wrong_yes: float = 0.0  # per "no" answer: heard as "yes"
    # --- physics (faults.world) ------------------------------------------------------------
    slip: float = 0.0  # per carry: the held object slips out of the fingers mid-transport
    user_moves_object: float = 0.0  # per run: the user moves a resting object mid-task
    unreachable_target: float = 0.0  # per run: the target starts out of the arm's reach
    # --- robot backend (faults.robot), per move_to goal -------------------------------------
    ik_failure: float = 0.0
    joint_limit: float = 0.0

    def __post_init__(self) -> None:
        _in_range("gaze_dropout", self.gaze_dropout, 0.0, MAX_GAZE_DROPOUT)
        burst = _number("gaze_burst_s", self.gaze_burst_s)
        if not 0.0 < burst <= MAX_GAZE_BURST_S:
            raise ValueError(f"FaultConfig.gaze_burst_s must be in (0, {MAX_GAZE_BURST_S:g}] s, "
                             f"got {self.gaze_burst_s!r}")
        _in_range("gaze_noise_deg", self.gaze_noise_deg, 0.0, MAX_GAZE_NOISE_DEG)
        offset = self.gaze_offset_deg
        if isinstance(offset, (str, bytes)) or not hasattr(offset, "__len__") or len(offset) != 2:
            raise ValueError("FaultConfig.gaze_offset_deg must be two numbers (yaw, pitch) in "
                             f"degrees, got {offset!r}")
        for k, v in enumerate(offset):
            _in_range(f"gaze_offset_deg[{k}]", v, -MAX_GAZE_OFFSET_DEG, MAX_GAZE_OFFSET_DEG)
        object.__setattr__(self, "gaze_offset_deg", (float(offset[0]), float(offset[1])))
        if not isinstance(self.blink_storm, bool):
            _in_range("blink_storm", self.blink_storm, 0.0, MAX_BLINK_RATE_HZ)
        for name in PROBABILITY_FIELDS:
            _in_range(name, getattr(self, name), 0.0, 1.0)

    # --- derived -------------------------------------------------------------------------
    @property
    def blink_rate_hz(self) -> float:
        """Blinks per second that :attr:`blink_storm` stands for (0: off)."""
        if isinstance(self.blink_storm, bool):
            return BLINK_STORM_HZ if self.blink_storm else 0.0
        return float(self.blink_storm)

    @property
    def active(self) -> tuple[str, ...]:
        """The names of the faults this config switches on."""
        out = [name for name in _FAULT_FIELDS if name != "gaze_offset_deg"
               and name != "blink_storm" and getattr(self, name) > 0]
        if any(self.gaze_offset_deg):
            out.append("gaze_offset_deg")
        if self.blink_rate_hz > 0:
            out.append("blink_storm")
        return tuple(sorted(out, key=_FAULT_FIELDS.index))

    # --- (de)serialisation ---------------------------------------------------------------
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> FaultConfig:
        """A config from a mapping of field names (a JSON/YAML block); unknown names and bad
        values raise ``ValueError`` naming the field."""
        if not isinstance(data, Mapping):
            raise ValueError(f"FaultConfig.from_mapping needs a mapping, got {data!r}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(str(k) for k in data if k not in known)
        if unknown:
            raise ValueError(f"FaultConfig: unknown field(s) {unknown}; known: {sorted(known)}")
        values = dict(data)
        if "gaze_offset_deg" in values and isinstance(values["gaze_offset_deg"], list):
            values["gaze_offset_deg"] = tuple(values["gaze_offset_deg"])
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; ``from_mapping(c.to_dict()) == c``."""
        out = dataclasses.asdict(self)
        out["gaze_offset_deg"] = list(self.gaze_offset_deg)
        return out

    @classmethod
    def preset(cls, name: str) -> FaultConfig:
        """A named set of faults: one of :data:`PRESETS` ("none", "gaze", "perception",
        "speech", "robot", "world", "all")."""
        try:
            return cls.from_mapping(PRESETS[name])
        except KeyError:
            raise ValueError(f"unknown FaultConfig preset {name!r}; known: {sorted(PRESETS)}") \
                from None

    def replace(self, **changes: Any) -> FaultConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


_FAULT_FIELDS: list[str] = [f.name for f in dataclasses.fields(FaultConfig)
                            if f.name != "gaze_burst_s"]
#: every fault kind a :class:`~glance_say_bt.faults.log.FaultLog` may record
FAULT_KINDS: tuple[str, ...] = (*_FAULT_FIELDS, "stop")

_GAZE = {"gaze_dropout": 0.2, "gaze_burst_s": 0.3, "gaze_noise_deg": 1.0,
         "gaze_offset_deg": (1.0, -0.5), "blink_storm": True}
_PERCEPTION = {"detector_miss": 0.05, "detector_false_positive": 0.05,
               "detector_label_swap": 0.02, "track_switch": 0.02}
_SPEECH = {"word_substitution": 0.1, "wrong_yes": 0.1}
_ROBOT = {"ik_failure": 0.05, "joint_limit": 0.05}
_WORLD = {"slip": 0.3, "user_moves_object": 0.3, "unreachable_target": 0.1}

#: the presets :meth:`FaultConfig.preset` knows; "all" is each group at a milder rate, so a
#: run still has a fair chance to finish and the reactions to faults can be told apart
PRESETS: dict[str, dict[str, Any]] = {
    "none": {},
    "gaze": _GAZE,
    "perception": _PERCEPTION,
    "speech": _SPEECH,
    "robot": _ROBOT,
    "world": _WORLD,
    "all": {
        "gaze_dropout": 0.1, "gaze_burst_s": 0.3, "gaze_noise_deg": 0.5,
        "gaze_offset_deg": (0.5, 0.0), "blink_storm": 0.5,
        "detector_miss": 0.02, "detector_false_positive": 0.02, "detector_label_swap": 0.01,
        "track_switch": 0.01, "word_substitution": 0.05, "wrong_yes": 0.05,
        "slip": 0.1, "user_moves_object": 0.1, "unreachable_target": 0.05,
        "ik_failure": 0.02, "joint_limit": 0.02,
    },
}
