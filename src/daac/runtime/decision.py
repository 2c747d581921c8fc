"""One batch of DAAC decisions and what explains them: the type both backends return.

:class:`daac.compose.Composer` (torch skills) and :class:`daac.runtime.Navigator`
(an exported folder on numpy / onnxruntime) fill the same six fields, so the
runner, the shield, the bridge and the ROS nodes read one type. Numpy only:
it sits in the runtime (tier 3), below ``compose``, so both may import it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Decision:
    """One batch of decisions, with what explains them.

    Attributes:
        action: chosen action per robot (N,) int64, eq. (17).
        lam: weight of the Avoidance network w_o / w_g per robot (N,) (lambda of
            eq. 14; inf when w_g = 0).
        v_o: the Avoidance network's value V_o (N,).
        q_g, q_o: each skill's Q-values (N, A); q: the fused ones (N, A), -inf
            for actions left out of eq. (17)'s argmax (a composer's ``exclude``,
            an exported navigator's ``exclude_actions``). A skill the composer was built
            without (its rule never weighs it) reads NaN here, as does ``v_o``
            without an Avoidance skill.
    """

    action: np.ndarray
    lam: np.ndarray
    v_o: np.ndarray
    q_g: np.ndarray
    q_o: np.ndarray
    q: np.ndarray
