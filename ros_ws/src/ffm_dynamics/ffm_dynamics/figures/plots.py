# SPDX-License-Identifier: Apache-2.0
"""The run plots shared by ``make demo`` and ``ffm-analyze --plot``: PNG files via matplotlib.

Inputs are plain arrays over ticks (no ROS, no core objects), so a caller can fill them from
core Ticks, from received messages or from a bag:

- ``t`` (T,) time of each tick [s] (e.g. seconds since the first stamp);
- ``sigma_g`` (T,) sigma_min(Gamma) and ``sigma_min_j`` (T,) sigma_min(J_oplus) [SI, mixed];
- ``tier`` (T,) ``Conditioning.tier`` / ``int(Tier)``: 0 exact, 1 damped, 2 frozen;
- ``sigma_c2``, ``sigma_c3``: thresholds in force, scalars or (T,) [units of sigma_g];
- ``n_hat`` (T, n) first self-motion direction, a unit vector of ker J_oplus [rad/s per unit
  zeta] (n may be 0, as for r = 0);
- ``zeta`` (T,) first self-motion speed; ``joint_names`` (n,) labels of ``n_hat``;
- ``ee_sigma_held`` (T, m) each end effector's held sigma_min (``Conditioning.ee_sigma_held``)
  and ``ee_frames`` (m,) their names, optional: drawn when there are several EEs.

Figures are built with :class:`matplotlib.figure.Figure` directly (no pyplot, no display).
"""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

__all__ = ['TIER_STYLE', 'conditioning_figure', 'save_plots', 'self_motion_figure']

#: Tier number -> (label, band colour).
TIER_STYLE = {0: ('exact', '#2ca02c'), 1: ('damped', '#ff7f0e'), 2: ('frozen', '#d62728')}
BAND_ALPHA = 0.15


def _tier_bands(ax, t, tier):
    """Shade each run of equal tier over its time span; return legend handles."""
    t = np.asarray(t, dtype=float)
    tier = np.asarray(tier, dtype=int)
    if t.size == 0:
        return []
    edges = np.flatnonzero(np.diff(tier)) + 1
    starts = np.concatenate(([0], edges))
    ends = np.concatenate((edges, [t.size]))
    step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    for start, end in zip(starts, ends):
        right = t[end] if end < t.size else t[-1] + step
        ax.axvspan(t[start], right, color=TIER_STYLE[int(tier[start])][1], alpha=BAND_ALPHA,
                   linewidth=0)
    return [Patch(color=TIER_STYLE[k][1], alpha=BAND_ALPHA * 2, label=f'{TIER_STYLE[k][0]} tier')
            for k in sorted(set(tier.tolist()))]


def conditioning_figure(t, sigma_g, sigma_min_j, tier, sigma_c2, sigma_c3, *,
                        title='Conditioning', ee_sigma_held=None, ee_frames=()) -> Figure:
    """sigma_G and sigma_min(J_oplus) over time, tier bands shaded, thresholds drawn; with
    several end effectors, each one's held sigma_min too."""
    t = np.asarray(t, dtype=float)
    fig = Figure(figsize=(10, 4.5), layout='constrained')
    ax = fig.add_subplot()
    handles = _tier_bands(ax, t, tier)
    lines = ax.plot(t, sigma_g, color='k', linewidth=1.5, label='sigma_G = sigma_min(Gamma)')
    lines += ax.plot(t, sigma_min_j, color='tab:blue', linewidth=1.0,
                     label='sigma_min(J_oplus)')
    held = np.zeros((t.size, 0)) if ee_sigma_held is None else np.asarray(
        ee_sigma_held, dtype=float).reshape(t.size, -1)
    if held.shape[1] > 1:
        for i in range(held.shape[1]):
            frame = ee_frames[i] if i < len(ee_frames) else f'EE {i}'
            lines += ax.plot(t, held[:, i], ':', linewidth=1.2, label=f'held sigma_min {frame}')
    else:
        held = held[:, :0]
    lines += ax.plot(t, np.broadcast_to(sigma_c2, t.shape), '--', color=TIER_STYLE[1][1],
                     label='sigma_c2 (exact / damped)')
    lines += ax.plot(t, np.broadcast_to(sigma_c3, t.shape), '--', color=TIER_STYLE[2][1],
                     label='sigma_c3 (damped / frozen)')
    values = np.concatenate([np.ravel(sigma_g), np.ravel(sigma_min_j), np.ravel(held)])
    if values.size and np.all(values > 0.0):
        ax.set_yscale('log')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('singular value [SI, mixed units]')
    ax.set_title(title)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(handles=lines + handles, loc='best', fontsize='small')
    return fig


def self_motion_figure(t, n_hat, zeta, joint_names, *, tier=None,
                       title='Self-motion') -> Figure:
    """The components of n_hat and the self-motion speed zeta over time (tier bands shaded)."""
    t = np.asarray(t, dtype=float)
    n_hat = np.asarray(n_hat, dtype=float).reshape(t.size, -1)
    fig = Figure(figsize=(10, 6), layout='constrained')
    ax_n, ax_z = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    for ax in (ax_n, ax_z):
        if tier is not None:
            handles = _tier_bands(ax, t, tier)
        ax.grid(True, alpha=0.3)
    for i in range(n_hat.shape[1]):
        label = joint_names[i] if i < len(joint_names) else f'joint {i}'
        ax_n.plot(t, n_hat[:, i], linewidth=1.0, label=label)
    ax_n.set_ylabel('n_hat [rad/s per unit zeta]')
    ax_n.set_title(title if n_hat.shape[1] else f'{title}: no redundancy (r = 0)')
    lines, _ = ax_n.get_legend_handles_labels()
    if lines or tier is not None:
        ax_n.legend(handles=lines + (handles if tier is not None else []), loc='best',
                    fontsize='small', ncols=2)
    ax_z.plot(t, zeta, color='k', linewidth=1.0)
    ax_z.set_ylabel('zeta = z_a . v')
    ax_z.set_xlabel('time [s]')
    return fig


def save_plots(directory, t, sigma_g, sigma_min_j, tier, sigma_c2, sigma_c3, n_hat, zeta,
               joint_names, *, title='', ee_sigma_held=None, ee_frames=()) -> list:
    """Write ``conditioning.png`` and ``self_motion.png`` into ``directory``; return paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    prefix = f'{title}: ' if title else ''
    figures = {
        'conditioning.png': conditioning_figure(t, sigma_g, sigma_min_j, tier, sigma_c2,
                                                sigma_c3, title=f'{prefix}conditioning',
                                                ee_sigma_held=ee_sigma_held,
                                                ee_frames=ee_frames),
        'self_motion.png': self_motion_figure(t, n_hat, zeta, joint_names, tier=tier,
                                              title=f'{prefix}self-motion'),
    }
    paths = []
    for name, fig in figures.items():
        path = directory / name
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths
