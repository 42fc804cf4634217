"""The force distributions of the controller (``[controller] distribution``): one code for each,
in both dimensions.

How the body wrench demand is shared among the anchored booms:

- ``pinv`` (:data:`PINV`): the least-norm ``H^dagger`` of the paper, in both dimensions;
- ``pretension`` (:data:`PRETENSION`): every boom pulled at least to a pretension floor;
- ``qp`` (:data:`QP`): the tensions nearest a target, with effort limits, boom safety and grip
  cones as constraints (planar :mod:`reachbot.control.distribution`, spatial
  :mod:`reachbot.control.distribution3d`);
- ``weighted`` (:data:`WEIGHTED`, 3D only): contact forces of least effort-weighted norm
  (:func:`reachbot.control.spatial.distributed_forces`).

The planar scenario schema refuses ``weighted`` (:data:`METHODS_OF`); the loops read the code
from the parameter vector (``P_DIST``).
"""

from __future__ import annotations

PINV = 0
PRETENSION = 1
QP = 2
WEIGHTED = 3

#: Method name to code.
METHODS = {"pinv": PINV, "pretension": PRETENSION, "qp": QP, "weighted": WEIGHTED}
#: The methods each dimension has.
METHODS_OF = {2: ("pinv", "pretension", "qp"), 3: ("pinv", "weighted", "pretension", "qp")}
