"""What the MJCF reader and writer share: the map between MJCF equalities and Pinocchio's constraint types.

A 3-D cut (``CONTACT_3D``, ``<loop_joint type="spherical">``) is an MJCF ``<connect>``, a 6-D cut
(``CONTACT_6D``, a fixed cut: a weld) a ``<weld>``.
"""

from __future__ import annotations

import pinocchio as pin

#: The loop type (:class:`~pus3sp.closedchain.chain.LoopJoint`'s ``type``) of each constraint type.
LOOP_TYPE_OF_CONTACT = {pin.ContactType.CONTACT_3D: "spherical", pin.ContactType.CONTACT_6D: "fixed"}
#: The MJCF equality element that writes each constraint type.
EQUALITY_OF_CONTACT = {pin.ContactType.CONTACT_3D: "connect", pin.ContactType.CONTACT_6D: "weld"}
#: The constraint type each loop-closing MJCF equality element reads as.
CONTACT_OF_EQUALITY = {"connect": pin.ContactType.CONTACT_3D, "weld": pin.ContactType.CONTACT_6D}
