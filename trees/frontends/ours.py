"""Glance-Say (``ours``), the method the comparison is about: sticky-glance intent, speech,
continuous shared control and a confirmation before acting.

Why a module of its own: one module per interaction method. Ours is the thinnest, since
its interaction is the root's own confirmation subtree
(:func:`~glance_say_bt.trees.dialogue.confirmation_subtree`); the baselines and ablations
differ from it in their own modules.
"""

from __future__ import annotations

from glance_say_bt.trees.confirm import DEFAULT_CONFIRM
from glance_say_bt.trees.dialogue import confirmation_subtree
from glance_say_bt.trees.frontends.base import FrontEnd


class OursFrontEnd(FrontEnd):
    """Glance-Say: sticky-glance intent + speech + continuous shared control + confirmation
    (:func:`~glance_say_bt.trees.dialogue.confirmation_subtree`). The user glances at the
    object, says the command, looks at the destination while saying a deictic word for it,
    and answers the robot's "Shall I …?"."""

    name = "ours"
    label = "Glance-Say (ours)"
    shared_control = "continuous"
    takes_confirm = True

    def interaction(self, ctx, registry, matcher, dialogue, clock, shared_control,  # type: ignore[no-untyped-def]
                    confirm=DEFAULT_CONFIRM):
        return confirmation_subtree(ctx, registry, matcher, dialogue, clock,
                                    shared_control=shared_control, confirm=confirm)
