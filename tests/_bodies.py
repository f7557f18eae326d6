"""Random physically consistent rigid bodies, shared by the regressor and NAL tests."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def random_body(rng: np.random.Generator) -> tuple[float, np.ndarray, np.ndarray]:
    """(m, r_c, I_c) of a uniform box of random size, rotated: physically consistent."""
    m = rng.uniform(0.3, 3.0)
    a, b, c = rng.uniform(0.02, 0.4, size=3)
    I_p = m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    Q = Rotation.random(random_state=rng).as_matrix()
    return m, rng.uniform(-0.2, 0.2, size=3), Q @ np.diag(I_p) @ Q.T
