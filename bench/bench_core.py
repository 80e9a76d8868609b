# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the core's tick (``make bench``): step() per tier against the floor, per robot.

Robots: panda (n 7, m 1), baxter (n 14, m 2), tiago_pro (n 15, m 2) and talos (n 28, m 2), each
on the 100 kg bus of config/ffm_dynamics.yaml and config/baxter.yaml (inertia diag(10, 10, 10)
kg m^2), with the panda's thresholds (config/baxter.yaml: they fit baxter too).

The floor is what a tick cannot avoid, measured in the same run: the Pinocchio calls the core
makes (crba, computeCoriolisMatrix, computeCentroidalMapTimeVariation, and per end effector
getFrameJacobian and getFrameJacobianTimeVariation, LOCAL: docs/theory.md §Dynamics) plus the
SVDs a tick needs, through the same LAPACK routines step() uses, called from Python: J_oplus
(full) and Gamma (values); for m > 1 per EE its block (values), the other EEs' rows (full) and
the held product (values); for r > 1 the r x r polar factor of the continuity rule. step() is
the compiled tick; the target is TARGET x the floor in every tier the robot reaches among
random configurations. The compiled floor is the same work inside the compiled tick
(``CompiledTick.unavoidable``: the Pinocchio calls and the SVDs, of the matrices of a tick at
the same state, its r x r one of the continuity rule's N_hat^T N_prev as a running tick's),
what is left once no Python is called per step; the target of issue 19 is step() at most
COMPILED_TARGET x the compiled floor in every tier. Both targets set the exit status. Also
reported: the NumPy reference's step() (``ReferenceCore``); for the panda, the analytic
Gamma_ext_dot against a central difference. And, per robot, what a tick costs after the wait a
1 kHz node has between two ticks (``WAIT``, a sleep) against back to back, for the node's
call (``DynamicsCore.step_cdr``) and the compiled floor, paired block by block
(:func:`after_wait_us`): a node's ticks run with what the wait left of the caches.

Each figure is the best (lowest) of ``--rounds`` medians of ``--calls`` calls, the rounds of
all robots interleaved, because the machine is shared: the best round is the one least
disturbed. Each ratio is paired: in a round, a tier's ``step()`` and both floors are called
in turn, ``BLOCK`` calls at a time, and the round's ratio is the median of the one over the
median of the other; the ratio given is the median of the rounds'. A shared VM's speed can
change by half within a second (docs/benchmarks.md: the same ``step()`` 44 or 70-85 us a call
from one 50 ms stretch to the next, the compiled floor 30 or 44-52 us with it): a ratio of
figures from different moments measures that, a paired one does not. Writes
bench/results/core.json with the machine (CPU model, cores, 1-minute load).
"""

import argparse
import json
import platform
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pinocchio as pin
from machine import machine

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, Tier, load_robot
from ffm_dynamics.core.linalg import singular_values, svd_full
from ffm_dynamics.core.reference import ReferenceCore
from ffm_dynamics_core_cpp import CompiledTick

TARGET = 1.5
COMPILED_TARGET = 1.25
ROUNDS, CALLS = 7, 400
#: Calls of one figure in a row within a round (see round_medians_us).
BLOCK = 16
ROBOTS = ('panda', 'baxter', 'tiago_pro', 'talos')
BUS = {'base_mass': 100.0, 'base_inertia': [10.0, 10.0, 10.0]}
THRESHOLDS = SUGGESTED_THRESHOLDS['panda']
#: Random configurations tried per robot to find a state of each tier.
SEARCH = 4000
RESULTS = Path(__file__).resolve().parent / 'results' / 'core.json'
#: [s] the sleep before each call of :func:`after_wait_us`: a 1 kHz node's wait between ticks.
WAIT = 0.0009
#: Calls after a wait per block of :func:`after_wait_us` (each beside BLOCK back to back).
WAITED = 6


def round_medians_us(fns, calls):
    """The medians [us] of ``calls`` per-call timings of each of ``fns``, called in turn in
    blocks of :data:`BLOCK` calls, so that all of them meet the machine in the same state (a
    block is about a millisecond), each with the caches it warmed (one call each in turn
    would time every call with the caches of the others)."""
    clock = time.perf_counter_ns
    timings = np.empty((calls, len(fns)))
    for first in range(0, calls, BLOCK):
        block = range(first, min(first + BLOCK, calls))
        for j, fn in enumerate(fns):
            for k in block:
                start = clock()
                fn()
                timings[k, j] = (clock() - start) * 1e-3
    return [float(x) for x in np.median(timings, axis=0)]


def after_wait_us(fn, blocks):
    """``fn``'s cost back to back and after a ``WAIT`` sleep, paired: per block, the median of
    the warm second half of :data:`BLOCK` calls in a row and that of :data:`WAITED` calls each
    after a sleep; returns the medians over the blocks of both [us] and of their ratio."""
    clock = time.perf_counter_ns
    hot, waited = np.empty(BLOCK), np.empty(WAITED)
    rows = []
    for _ in range(blocks):
        for k in range(BLOCK):
            start = clock()
            fn()
            hot[k] = clock() - start
        for k in range(WAITED):
            time.sleep(WAIT)
            start = clock()
            fn()
            waited[k] = clock() - start
        warm, cold = np.median(hot[BLOCK // 2:]) * 1e-3, np.median(waited) * 1e-3
        rows.append((warm, cold, cold / warm))
    return [float(x) for x in np.median(np.array(rows), axis=0)]


def core_configuration(robot, q_pin):
    """The core's ``q`` (7 + n, an angle per continuous joint) from Pinocchio's."""
    out = []
    for j, joint in enumerate(robot.model.joints[1:]):
        part = q_pin[joint.idx_q:joint.idx_q + joint.nq]
        out.extend([np.arctan2(part[1], part[0])] if joint.nq == 2 and j >= 1 else part)
    return np.array(out)


def tier_of(sigma):
    if sigma >= THRESHOLDS['sigma_c2']:
        return Tier.EXACT
    return Tier.DAMPED if sigma >= THRESHOLDS['sigma_c3'] else Tier.FROZEN


def tier_states(robot):
    """One (q, v) per tier reached among :data:`SEARCH` random configurations (base at the
    origin, random velocity), in the core's form."""
    model = robot.model
    rng = np.random.default_rng(0)
    np.random.seed(0)  # pin.randomConfiguration draws from NumPy's global generator
    core = DynamicsCore(robot, **THRESHOLDS)
    found = {}
    for _ in range(SEARCH):
        q = core_configuration(robot, pin.randomConfiguration(model))
        q[:3] = 0.0
        v = rng.standard_normal(model.nv)
        core.reset()
        found.setdefault(tier_of(core.step(q, v).sigma_g), (q, v))
        if len(found) == 3:
            break
    return found


def floor_fn(robot, q, v, tick):
    """The unavoidable part of a tick at (q, v), as a closure (the SVDs of ``tick``'s
    matrices)."""
    model, data, fids = robot.model, robot.model.createData(), robot.ee_frame_ids
    q = robot.pinocchio_configuration(q)
    m, r = robot.m, robot.r
    j_oplus, gamma = tick.j_oplus.copy(), tick.gamma.copy()
    per_ee = []
    if m > 1:
        for i in range(m):
            block = j_oplus[6 * i:6 * i + 6].copy()
            others = np.delete(j_oplus, slice(6 * i, 6 * i + 6), axis=0)
            held = block @ svd_full(others)[2][6 * m - 6:].T
            per_ee.append((block, others, held))
    # n_hat^T n_prev of the continuity rule: near the identity from one tick to the next.
    rng = np.random.default_rng(1)
    polar = np.linalg.qr(np.eye(r) + 0.01 * rng.standard_normal((r, r)))[0] if r > 1 else None

    def floor():
        pin.crba(model, data, q)
        pin.computeCoriolisMatrix(model, data, q, v)
        pin.computeCentroidalMapTimeVariation(model, data, q, v)
        for fid in fids:
            pin.getFrameJacobian(model, data, fid, pin.LOCAL)
            pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL)
        svd_full(j_oplus)
        singular_values(gamma)
        for block, others, held in per_ee:
            singular_values(block)
            svd_full(others)
            singular_values(held)
        if polar is not None:
            svd_full(polar)
    return floor


def gamma_ext_at(model, data, fid, q, n_ref):
    """[Gamma; z_a^T] at q with the fewest calls a finite difference needs (one EE, r = 1)."""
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


def gamma_ext_dot_fns(robot, q0, v0, n_ref):
    """The panda's extra figures: central difference of Gamma_ext, and the time-variation
    calls beyond the centroidal map (with the map alone, to subtract)."""
    model, fid, data = robot.model, robot.ee_frame_id, robot.model.createData()
    dt = 1e-6

    def fd():
        plus = gamma_ext_at(model, data, fid, pin.integrate(model, q0, v0 * dt), n_ref)
        minus = gamma_ext_at(model, data, fid, pin.integrate(model, q0, -v0 * dt), n_ref)
        return (plus - minus) / (2.0 * dt)

    def dot_pin():
        pin.computeCentroidalMapTimeVariation(model, data, q0, v0)
        pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL)

    return {'fd': fd, 'dot_pin': dot_pin,
            'map': lambda: pin.computeCentroidalMap(model, data, q0)}


def setup(name):
    """The timed closures of one robot, keyed by figure, and its sizes and tiers."""
    robot = load_robot(name, **BUS)
    found = tier_states(robot)
    fns = {}
    for tier, (q, v) in found.items():
        for kind, prefix in ((DynamicsCore, ''), (ReferenceCore, 'reference ')):
            core = kind(robot, **THRESHOLDS)
            if tier == Tier.FROZEN:
                higher = found.get(Tier.EXACT) or found.get(Tier.DAMPED)
                if higher is None:
                    break
                core.step(*higher)
            if core.step(q, v).tier != tier:
                break
            fns[prefix + tier.name] = (lambda c=core, s=(q, v): c.step(*s))
    tiers = [t for t in Tier if t.name in fns and 'reference ' + t.name in fns]
    q0, v0 = found[tiers[0]]
    first = DynamicsCore(robot, **THRESHOLDS)
    tick = first.step(q0, v0)
    fns['floor'] = floor_fn(robot, q0, v0, tick)
    compiled = CompiledTick(robot.model, tuple(robot.ee_frame_ids), tuple(Tier))
    compiled.set_thresholds(THRESHOLDS['sigma_c2'], THRESHOLDS['sigma_c3'],
                            THRESHOLDS['lambda_j'], 0.0)
    q0_pin = robot.pinocchio_configuration(q0)
    # The matrices its floor's SVDs take; twice, so that the continuity rule's r x r one is
    # of a basis continued, as every tick's but the first.
    compiled.step(q0_pin, v0)
    compiled.step(q0_pin, v0)
    fns['floor_compiled'] = lambda: compiled.unavoidable(q0_pin, v0)
    node_core = DynamicsCore(robot, **THRESHOLDS)
    fns['step_cdr'] = lambda: node_core.step_cdr(q0, v0, 1, 'world')
    if robot.m == 1 and robot.r == 1:
        fns.update(gamma_ext_dot_fns(robot, q0_pin, v0, tick.n_hat))
    sizes = {'n': robot.n, 'm': robot.m, 'r': robot.r}
    return fns, sizes, [t.name for t in tiers]


def report(name, sizes, tiers, best, paired):
    """Print one robot's table; return its ratios to the floor (step() and reference) and to
    the compiled floor, each the median of its rounds' paired ratios (``paired``, by key)."""
    ratio = {key: float(np.median(values)) for key, values in paired.items()}
    print(f'\n{name} (n {sizes["n"]}, m {sizes["m"]}, r {sizes["r"]}); tiers reached: '
          + ', '.join(tiers))
    print(f'{"":<24}{"best [us]":>10}{"x floor":>10}  (x: paired, median of the rounds)')
    print(f'{"floor":<24}{best["floor"]:>10.1f}{1.0:>10.2f}  (Pinocchio calls + SVDs, '
          'from Python)')
    print(f'{"compiled floor":<24}{best["floor_compiled"]:>10.1f}'
          f'{ratio["floor_compiled"]:>10.2f}  (the same calls and SVDs, in C++)')
    ratios, compiled_ratios, reference_ratios = {}, {}, {}
    for tier in tiers:
        ratios[tier] = ratio[tier]
        compiled_ratios[tier] = ratio['compiled ' + tier]
        verdict = 'ok' if ratios[tier] <= TARGET else f'OVER {TARGET:g}x'
        compiled_verdict = ('ok' if compiled_ratios[tier] <= COMPILED_TARGET
                            else f'OVER {COMPILED_TARGET:g}x')
        print(f'{"step() " + tier:<24}{best[tier]:>10.1f}{ratios[tier]:>10.2f}  {verdict:<10}'
              f'{compiled_ratios[tier]:.2f}x the compiled floor {compiled_verdict}')
    for tier in tiers:
        reference_ratios[tier] = ratio['reference ' + tier]
        print(f'{"NumPy " + tier:<24}{best["reference " + tier]:>10.1f}'
              f'{reference_ratios[tier]:>10.2f}  (ReferenceCore.step())')
    if 'fd' in best:
        analytic = best['dot_pin'] - best['map'] + best[tiers[0]] - best.get('FROZEN', 0.0)
        print(f'{"Gamma_ext_dot FD":<24}{best["fd"]:>10.1f}'
              '  (2 evaluations of Gamma_ext at q +- v dt)')
        if 'FROZEN' in best:
            print(f'{"Gamma_ext_dot analytic":<24}{analytic:>10.1f}'
                  '  (time-variation calls beyond the map, + step() EXACT - FROZEN)')
    return ratios, compiled_ratios, reference_ratios, ratio['floor_compiled']


def time_round(fns, tiers, calls, medians, paired):
    """One round of one robot: each tier's step() paired with both floors, each reference
    step() with the floor, the other figures alone; appends to ``medians`` (by key, [us]) and
    to ``paired`` (by ratio: the tier, 'compiled ' + tier, 'reference ' + tier and
    'floor_compiled', each over the floor it was called beside)."""
    floor, compiled = fns['floor'], fns['floor_compiled']
    for tier in tiers:
        step_us, floor_us, compiled_us = round_medians_us((fns[tier], floor, compiled), calls)
        medians[tier].append(step_us)
        medians['floor'].append(floor_us)
        medians['floor_compiled'].append(compiled_us)
        paired[tier].append(step_us / floor_us)
        paired['compiled ' + tier].append(step_us / compiled_us)
        paired['floor_compiled'].append(compiled_us / floor_us)
    for tier in tiers:
        key = 'reference ' + tier
        step_us, floor_us = round_medians_us((fns[key], floor), calls)
        medians[key].append(step_us)
        medians['floor'].append(floor_us)
        paired[key].append(step_us / floor_us)
    for key in fns.keys() & {'fd', 'dot_pin', 'map'}:
        medians[key].extend(round_medians_us((fns[key],), calls))


def report_after_wait(waits):
    """Print the after-a-wait table: ``waits`` by robot, then by figure, of
    :func:`after_wait_us`'s (back to back, after a wait, ratio)."""
    print(f'\nafter a {WAIT * 1e3:g} ms sleep (a 1 kHz node\'s wait between ticks), against '
          'back to back, paired by block [us]:')
    for name, figures in waits.items():
        for key, label in (('step_cdr', 'step_cdr()'), ('floor_compiled', 'compiled floor')):
            warm, cold, ratio = figures[key]
            print(f'{name:<10}{label:<16}{warm:>8.1f} back to back{cold:>8.1f} after it'
                  f'{ratio:>7.2f}x')


def main(argv=None):
    """Measure, print the tables, write the JSON; exit 1 when a ratio is over TARGET (to the
    floor) or COMPILED_TARGET (to the compiled floor)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rounds', type=int, default=ROUNDS,
                        help=f'repeats; each figure is the best round median (default {ROUNDS})')
    parser.add_argument('--calls', type=int, default=CALLS,
                        help=f'calls per round and figure (default {CALLS})')
    parser.add_argument('--robots', nargs='+', default=list(ROBOTS), metavar='ROBOT',
                        help=f'robots to time (default: {" ".join(ROBOTS)})')
    parser.add_argument('--results', type=Path, default=RESULTS, help='JSON file to write')
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f'--rounds {args.rounds}: at least 1')
    if args.calls < 1:
        parser.error(f'--calls {args.calls}: at least 1')
    for name in args.robots:
        if name not in ROBOTS:
            parser.error(f'--robots {name}: one of {", ".join(ROBOTS)}')
    at_start = machine()
    robots = {name: setup(name) for name in args.robots}
    medians = {name: defaultdict(list) for name in robots}
    paired = {name: defaultdict(list) for name in robots}
    for _ in range(args.rounds):
        for name, (fns, _, tiers) in robots.items():
            time_round(fns, tiers, args.calls, medians[name], paired[name])
    # Blocks of after_wait_us: about 7 ms each, as many as the rounds' calls allow.
    blocks = max(1, args.rounds * args.calls // 50)
    waits = {name: {key: after_wait_us(fns[key], blocks) for key in ('step_cdr', 'floor_compiled')}
             for name, (fns, _, _) in robots.items()}
    at_end = machine()
    print(f'ffm_dynamics core bench: on a 100 kg bus; each figure the best of {args.rounds} '
          f'medians of {args.calls} calls, each ratio the median of the rounds\' paired ones, '
          'same run')
    print(f'machine: {at_start["cpu"]}, {at_start["cores"]} cores, 1-minute load '
          f'{at_start["load_1min"]:.1f} at the start, {at_end["load_1min"]:.1f} at the end')
    out, met, compiled_met = {}, True, True
    for name, (_, sizes, tiers) in robots.items():
        best = {key: min(values) for key, values in medians[name].items()}
        ratios, compiled_ratios, reference_ratios, compiled_floor_ratio = report(
            name, sizes, tiers, best, paired[name])
        met = met and max(ratios.values()) <= TARGET
        compiled_met = compiled_met and max(compiled_ratios.values()) <= COMPILED_TARGET
        out[name] = {**sizes, 'tiers': tiers, 'best_us': best, 'round_medians_us':
                     medians[name], 'round_ratios': paired[name], 'ratio_to_floor': ratios,
                     'compiled_floor_ratio': compiled_floor_ratio,
                     'ratio_to_compiled_floor': compiled_ratios,
                     'reference_ratio_to_floor': reference_ratios}
    report_after_wait(waits)
    for name, figures in waits.items():
        out[name]['after_wait_us'] = {key: dict(zip(('back_to_back', 'after_wait', 'ratio'),
                                                    values)) for key, values in figures.items()}
    print(f'\ntarget: step() at most {TARGET:g}x the floor for every robot and tier: '
          + ('met' if met else 'NOT met'))
    print(f'target: step() at most {COMPILED_TARGET:g}x the compiled floor for every robot and '
          'tier: ' + ('met' if compiled_met else 'NOT met'))
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps({
        'bus': BUS, 'thresholds': THRESHOLDS, 'rounds': args.rounds, 'calls': args.calls,
        'wait_s': WAIT,
        'target_ratio': TARGET, 'met': met, 'compiled_target_ratio': COMPILED_TARGET,
        'compiled_met': compiled_met, 'robots': out,
        'machine': {**at_start, 'load_1min_end': at_end['load_1min']},
        'python': platform.python_version(), 'pinocchio': pin.__version__,
        'numpy': np.__version__, 'arch': platform.machine(),
    }, indent=2) + '\n')
    print(f'wrote {args.results}')
    return 0 if met and compiled_met else 1


if __name__ == '__main__':
    sys.exit(main())
