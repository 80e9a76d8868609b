# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the core's tick (``make bench``): step() per tier against the floor.

The floor is what a tick cannot avoid, measured in the same run: the Pinocchio calls (crba,
computeCoriolisMatrix, computeCentroidalMapTimeVariation, getFrameJacobian,
getFrameJacobianTimeVariation) plus one SVD of J_oplus (full) and one of Gamma (values only),
through the same LAPACK routines step() uses, called from Python. step() is the compiled tick;
the target is TARGET x the floor in every tier. Also reported: the compiled floor (the same
calls made inside the compiled tick, ``CompiledTick.unavoidable``) and the NumPy reference's
step() (``ReferenceCore``). Prints medians and ratios for the panda on a 100 kg bus, and writes
them to bench/results/core.json.
"""

import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, Tier, load_robot
from ffm_dynamics.core.linalg import singular_values, svd_full
from ffm_dynamics.core.reference import ReferenceCore
from ffm_dynamics_core_cpp import CompiledTick

TARGET = 1.5
ROUNDS, CALLS = 7, 400
RESULTS = Path(__file__).resolve().parent / 'results' / 'core.json'


def median_us(fn, timings):
    """Append ``CALLS`` per-call timings of ``fn`` (microseconds) to ``timings``."""
    clock = time.perf_counter_ns
    for _ in range(CALLS):
        start = clock()
        fn()
        timings.append((clock() - start) * 1e-3)


def tier_states(robot, thresholds):
    """One (q, v) per tier, and a state of a higher tier to step before freezing."""
    model = robot.model
    rng = np.random.default_rng(0)
    core = DynamicsCore(robot, **thresholds)
    found = {}
    while len(found) < 3:
        q = pin.randomConfiguration(model)
        q[:3] = 0.0
        v = rng.standard_normal(model.nv)
        core.reset()
        sigma = core.step(q, v).sigma_g
        tier = (Tier.EXACT if sigma >= thresholds['sigma_c2'] else
                Tier.DAMPED if sigma >= thresholds['sigma_c3'] else Tier.FROZEN)
        found.setdefault(tier, (q, v))
    return found


def floor_fn(robot, q, v):
    """The unavoidable part of a tick, as a closure."""
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    core = DynamicsCore(robot, **SUGGESTED_THRESHOLDS['panda'])
    tick = core.step(q, v)
    j_oplus, gamma = tick.j_oplus.copy(), tick.gamma.copy()

    def floor():
        pin.crba(model, data, q)
        pin.computeCoriolisMatrix(model, data, q, v)
        pin.computeCentroidalMapTimeVariation(model, data, q, v)
        pin.getFrameJacobian(model, data, fid, pin.LOCAL)
        pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL)
        svd_full(j_oplus)
        singular_values(gamma)
    return floor


def gamma_ext_at(model, data, fid, q, n_ref):
    """[Gamma; z_a^T] at q with the fewest calls a finite difference needs."""
    ag = pin.computeCentroidalMap(model, data, q)
    pin.computeJointJacobians(model, data, q)
    j_e = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
    mass_matrix = pin.crba(model, data, q)
    jcom = ag[:3] / data.mass[0]
    r_bw = jcom[:, :3].T
    out = np.zeros((model.nv, model.nv))
    out[:3] = jcom
    out[3:6, 3:6] = np.eye(3)
    out[6:12] = j_e
    out[6:9] -= j_e[:3, :3] @ r_bw @ jcom
    n = svd_full(out[6:12, 6:])[2][6]
    n = n if n @ n_ref >= 0.0 else -n
    k = np.concatenate((-(r_bw @ jcom[:, 6:] @ n), np.zeros(3), n))
    z = mass_matrix @ k / (k @ mass_matrix @ k)
    z[:3] = 0.0
    out[12] = z
    return out


def main():
    """Measure, print the table, write the JSON."""
    thresholds = SUGGESTED_THRESHOLDS['panda']
    robot = load_robot('panda', base_mass=100.0, base_inertia=[10.0, 10.0, 10.0])
    model, fid = robot.model, robot.ee_frame_id
    found = tier_states(robot, thresholds)
    cores, references = {}, {}
    for tier, (q, v) in found.items():
        for kind, out in ((DynamicsCore, cores), (ReferenceCore, references)):
            core = kind(robot, **thresholds)
            if tier == Tier.FROZEN:
                core.step(*found[Tier.EXACT])
            assert core.step(q, v).tier == tier
            out[tier] = core
    q0, v0 = found[Tier.EXACT]
    floor = floor_fn(robot, q0, v0)
    compiled = CompiledTick(model, fid, tuple(Tier))
    compiled.set_thresholds(thresholds['sigma_c2'], thresholds['sigma_c3'],
                            thresholds['lambda_j'], 0.0)
    compiled.step(q0, v0)  # the J_oplus and Gamma its floor's SVDs take
    data = model.createData()
    n_ref = cores[Tier.EXACT].step(q0, v0).n_hat
    dt = 1e-6

    def fd_gamma_ext_dot():
        plus = gamma_ext_at(model, data, fid, pin.integrate(model, q0, v0 * dt), n_ref)
        minus = gamma_ext_at(model, data, fid, pin.integrate(model, q0, -v0 * dt), n_ref)
        return (plus - minus) / (2.0 * dt)

    def analytic_pinocchio_part():
        pin.computeCentroidalMapTimeVariation(model, data, q0, v0)
        pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL)

    def map_only():
        pin.computeCentroidalMap(model, data, q0)

    steps = {t.name: (lambda c=cores[t], s=found[t]: c.step(*s)) for t in Tier}
    steps.update({f'reference {t.name}': (lambda c=references[t], s=found[t]: c.step(*s))
                  for t in Tier})
    timings = {key: [] for key in ('floor', 'floor_compiled', 'fd', 'dot_pin', 'map', *steps)}
    for _ in range(ROUNDS):
        median_us(floor, timings['floor'])
        median_us(lambda: compiled.unavoidable(q0, v0), timings['floor_compiled'])
        for name, fn in steps.items():
            median_us(fn, timings[name])
        median_us(fd_gamma_ext_dot, timings['fd'])
        median_us(analytic_pinocchio_part, timings['dot_pin'])
        median_us(map_only, timings['map'])
    med = {key: float(np.median(value)) for key, value in timings.items()}

    print('ffm_dynamics core bench: panda on a 100 kg bus, median of '
          f'{ROUNDS * CALLS} calls each, same run')
    print(f'{"":<22}{"median [us]":>12}{"x floor":>10}')
    print(f'{"floor":<22}{med["floor"]:>12.1f}{1.0:>10.2f}  (Pinocchio calls + SVDs, from Python)')
    print(f'{"compiled floor":<22}{med["floor_compiled"]:>12.1f}'
          f'{med["floor_compiled"] / med["floor"]:>10.2f}  (the same calls, in C++)')
    ratios, reference_ratios = {}, {}
    for tier in Tier:
        ratios[tier.name] = med[tier.name] / med['floor']
        verdict = 'ok' if ratios[tier.name] <= TARGET else f'OVER {TARGET:g}x'
        print(f'{"step() " + tier.name:<22}{med[tier.name]:>12.1f}{ratios[tier.name]:>10.2f}'
              f'  {verdict}')
    for tier in Tier:
        key = f'reference {tier.name}'
        reference_ratios[tier.name] = med[key] / med['floor']
        print(f'{"NumPy " + tier.name:<22}{med[key]:>12.1f}{reference_ratios[tier.name]:>10.2f}'
              '  (ReferenceCore.step())')
    analytic = med['dot_pin'] - med['map'] + med['EXACT'] - med['FROZEN']
    print(f'{"Gamma_ext_dot FD":<22}{med["fd"]:>12.1f}'
          '  (2 evaluations of Gamma_ext at q +- v dt)')
    print(f'{"Gamma_ext_dot analytic":<22}{analytic:>12.1f}'
          '  (time-variation calls beyond the map, + step() EXACT - FROZEN)')
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({
        'robot': 'panda, 100 kg bus diag(10, 10, 10)', 'thresholds': thresholds,
        'median_us': med, 'ratio_to_floor': ratios, 'target_ratio': TARGET,
        'compiled_floor_ratio': med['floor_compiled'] / med['floor'],
        'reference_ratio_to_floor': reference_ratios,
        'gamma_ext_dot_us': {'finite_difference': med['fd'], 'analytic': analytic},
        'python': platform.python_version(), 'pinocchio': pin.__version__,
        'numpy': np.__version__, 'machine': platform.machine(),
    }, indent=2) + '\n')
    print(f'wrote {RESULTS}')
    return 0 if max(ratios.values()) <= TARGET else 1


if __name__ == '__main__':
    sys.exit(main())
