# SPDX-License-Identifier: Apache-2.0
"""The conditioning claim: sigma_G tracks sigma_min(J_oplus) in rank."""

import numpy as np
import pytest
from core_cases import ALL_CASES, NO_FREEZE, robot, states, ticks
from scipy.stats import spearmanr

from ffm_dynamics.core import DynamicsCore


@pytest.mark.parametrize('case', ALL_CASES, ids='-'.join)
def test_spearman_sigma_g_against_sigma_min_j_at_least_0_997(case):
    core = DynamicsCore(robot(*case), **NO_FREEZE)
    pairs = [(t.sigma_g, t.sigma_min_j) for t in ticks(*case)]
    for q0, v in states(*case)[:20]:  # paths toward the stretched-arm singularity
        core.reset()
        for s in np.linspace(0.0, 1.0, 20):
            q = q0.copy()
            q[7:] *= 1.0 - s
            t = core.step(q, v)
            pairs.append((t.sigma_g, t.sigma_min_j))
    sigma_g, sigma_j = np.array(pairs).T
    rho = spearmanr(sigma_g, sigma_j).statistic
    print(f'Spearman rho(sigma_G, sigma_min(J_oplus)) {"-".join(case)}: {rho:.5f} '
          f'over {len(pairs)} configurations')
    assert rho >= 0.997
