"""Random plants to check an identification against: each LuGre parameter
drawn within x0.5-x2 of the seed's (log-uniform), Fs at least 1.2 Fc, beta1
the plant's convention sqrt(beta0 J)."""

from __future__ import annotations

import math

import numpy as np

from nsklab.host.identify.lab import NOMINAL_J
from nsklab.plant import LUGRE_LINK1, LUGRE_LINK2, LuGreParameters


def random_plants(n: int, seed: int = 11) -> list[tuple[LuGreParameters, LuGreParameters]]:
    """`n` plants, (link 1, link 2) each, from the generator seeded `seed`."""
    rng = np.random.default_rng(seed)

    def draw(base, j):
        def k():
            return float(np.exp(rng.uniform(math.log(0.5), math.log(2))))

        fc = base.fc * k()
        fs = max(base.fs * k(), 1.2 * fc)
        beta0 = base.beta0 * k()
        return LuGreParameters(fc=fc, fs=fs, ws=base.ws * k(), beta0=beta0, beta1=math.sqrt(beta0 * j),
                               beta2=base.beta2 * k())  # fmt: skip

    return [(draw(LUGRE_LINK1, NOMINAL_J[0]), draw(LUGRE_LINK2, NOMINAL_J[1])) for _ in range(n)]
