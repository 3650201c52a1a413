"""Specs: the names of the diagnosis calibration's contact models (docs/diagnosis.md §2), in a
module of their own so that the calibration file, the study spec and the CLI name them from
one place, as modbot.spec.responses does for the closed loop's responses."""

from __future__ import annotations

from typing import Literal, get_args

ContactModel = Literal["force", "force-torsion", "vertical"]
CONTACT_MODELS: tuple[str, ...] = get_args(ContactModel)
# The models that take any force at the grip point out near the table and while holding (and
# so carry early-warning thresholds that grow with that force).
FORCE_MODELS: tuple[str, ...] = ("force", "force-torsion")
# What a force model takes out of r while the closed hand carries its object above the near
# height (the lifted regime): every force at the grip point ('force'), or the held object's
# weight alone, a vertical force ('weight': only the object touches the hand up there, and a
# locked elbow's constraint torque lies mostly in the span of the other two; docs/diagnosis.md
# §2), or every force and, where an arm joint has just stopped, the weight alone too
# ('weight-if-stopped': a lock found as soon as under 'weight', the horizontal forces of a
# swinging grasp kept out of the alarms as under 'force'). The vertical model takes out the
# weight alone in any case.
LiftedContact = Literal["force", "weight", "weight-if-stopped"]
LIFTED_CONTACTS: tuple[str, ...] = get_args(LiftedContact)
