"""The longer sweep behind tests/integration/test_plant_robustness.py (slow).

Every suspension x payload (hook, ASPD; slender beam, regular payload) at rig and full scale,
started at rest at its static equilibrium for constant tensions drawn at random (seeded) inside
the bands F_s +- delta, 120 s in a calm and in the configuration's regular sea: the solver takes
every step. (Without a beam the ASPD starts in line with the rope, not at its equilibrium tilt,
so it swings by a few degrees even in a calm sea.)
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.integration.test_plant_robustness import CONFIGS, SEAS, bands, run_at_rest

pytestmark = pytest.mark.slow

SECONDS = 120.0
POINTS = 6
PLANTS = [(c, s, m) for c, s, m in itertools.product(CONFIGS, ("hook", "aspd"), ("sbp", "regular"))]


@pytest.mark.parametrize("plant", PLANTS, ids=["/".join(p) for p in PLANTS])
def test_random_in_band_tensions_never_fail(plant: tuple[str, str, str]) -> None:
    config, suspension, payload = plant
    p = CONFIGS[config](suspension, payload)
    f_s, delta = bands(p)
    rng = np.random.default_rng(20261215)
    failures = []
    for z in rng.uniform(-1.0, 1.0, (POINTS, 4)):
        tensions = [float(x) for x in f_s + z * delta]
        for sea in ("calm", SEAS[config]):
            _, error = run_at_rest(p, tensions, sea, SECONDS)
            if error is not None:
                failures.append(f"{sea} tensions {np.round(tensions, 2)} N: {error}")
    assert not failures, "\n".join(failures)
