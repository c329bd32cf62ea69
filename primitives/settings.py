"""The tunables the leaves and their geometry read (``ctx.settings``), with their defaults.

Why its own module: the leaves, the grasp and place geometry and the planner's checks all
read the same settings; here they are defined once, below all of them.
"""

from glance_say_bt.primitives.context import PrimitiveContext

#: settings (``ctx.settings``) the leaves read, with their defaults
DEFAULT_SETTINGS: dict[str, float] = {
    "approach_m": 0.10,  # transit height above a place target before descending
    "grasp_below_top_m": 0.06,  # a top grasp closes at most this far below the object's top
    "grasp_floor_m": 0.0,  # a grasp's TCP at least this far above the object's bottom
    "place_clearance_m": 0.005,  # a placed object's bottom this far above the surface
    "speed_mps": 0.8,  # transit speed (the robot caps it: the twin at 0.8, franky 0.25)
    "fine_speed_mps": 0.35,  # approach, place and push speed
    "hand_margin_m": 0.005,  # a grasp or place keeps the hand model this far from others
    "max_grasp_width_m": 0.078,  # the widest side the open fingers close across
    "side_approach_m": 0.06,  # a side grasp starts this far out from the object's side
    "side_pitch_rad": 0.35,  # a side grasp's approach dips this much below horizontal
    "side_back_m": 0.003,  # ... and closes at least this far short of the object's axis
    "pour_lead_m": 0.02,  # a pour's mouth stops this far short of the target's centre
    # ... and further by the contents' flight: they leave a container tipped past 90° at
    # about this speed along the pour (beads in the MuJoCo twin: 0.4-0.45 m/s)
    "pour_exit_speed_mps": 0.4,
    "pour_clearance_m": 0.05,  # a tilted container's lowest point above the target's top
}


def setting(ctx: PrimitiveContext, name: str) -> float:
    """A tunable from ``ctx.settings``, else :data:`DEFAULT_SETTINGS`."""
    return float(ctx.settings.get(name, DEFAULT_SETTINGS[name]))
