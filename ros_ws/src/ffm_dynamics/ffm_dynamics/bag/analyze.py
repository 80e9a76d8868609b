# SPDX-License-Identifier: Apache-2.0
"""``ffm-analyze``: the dynamics node's outputs computed offline from a bag, with plots and CSV.

    ffm-analyze BAG -o OUT [--params-file FILE] [--storage mcap|sqlite3] [--plot DIR]
                [--csv FILE] [--namespace /ffm_dynamics]
                [--joint-topic /joint_states] [--base-topic /base_state]

Reads ``joint_states`` (``sensor_msgs/JointState``) and ``base_state`` (``nav_msgs/Odometry``)
from ``BAG``, ticks the core on each joint state paired with the latest base state exactly as
the node does with the same parameter file (default: the package's
``config/ffm_dynamics.yaml``), and writes ``{namespace}/conditioning``, ``/self_motion`` and
``/reduced_dynamics`` into the new bag ``OUT`` (rosbag2, metadata version 9), stamped with the
joint states' stamps. ``OUT`` ending in ``.mcap`` or ``.db3`` names the bag directory without
that suffix and picks the storage. ``--plot DIR`` writes the demo's plots, ``--csv FILE`` one
row per tick. A bad bag, argument or parameter: one line on stderr, exit 2.
"""

from pathlib import Path

from ffm_dynamics.ros.params import ParameterError
from ffm_dynamics.runtime.cli import OneLineParser

from .analysis import BASE_TOPIC, JOINT_TOPIC, analyze, write_csv
from .bagio import STORAGES, BagError, run_cli
from .params_file import default_params_file, load_dynamics

__all__ = ['main', 'output_bag']

PROG = 'ffm-analyze'
SUFFIX_STORAGE = {'.mcap': 'mcap', '.db3': 'sqlite3'}


def output_bag(out: str, storage=None):
    """``(bag directory, storage)`` for ``-o OUT`` and ``--storage``."""
    path = Path(out)
    implied = SUFFIX_STORAGE.get(path.suffix)
    if implied:
        path = path.with_suffix('')
    return path, storage or implied or 'mcap'


def _parser():
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', help='input bag (directory, or its .mcap / .db3 file)')
    parser.add_argument('-o', '--output', required=True, help='output bag to create')
    parser.add_argument('--params-file', default=None,
                        help="the node's parameter file (default: config/ffm_dynamics.yaml)")
    parser.add_argument('--storage', choices=sorted(STORAGES), default=None,
                        help='storage of the output bag (default: mcap, or from the suffix)')
    parser.add_argument('--plot', metavar='DIR', help='write the plots (PNG) into DIR')
    parser.add_argument('--csv', metavar='FILE', help='write one row per tick into FILE')
    parser.add_argument('--namespace', default='/ffm_dynamics',
                        help="the node's namespace + name, prefix of the output topics")
    parser.add_argument('--joint-topic', default=JOINT_TOPIC)
    parser.add_argument('--base-topic', default=BASE_TOPIC)
    return parser


def _run(argv):
    args = _parser().parse_args(argv)
    params_file = args.params_file or default_params_file()
    try:
        robot, params, core = load_dynamics(params_file)
    except ParameterError as exc:
        raise BagError(f'{params_file}: {exc}') from None
    out, storage = output_bag(args.output, args.storage)
    series = analyze(args.bag, robot, params, core, out=out, storage=storage,
                     namespace=args.namespace.rstrip('/'), joint_topic=args.joint_topic,
                     base_topic=args.base_topic)
    if not series.rows:
        raise BagError(f'{args.bag}: no joint state could be ticked (refused: '
                       f'{dict(series.rejected) or "none"})')
    tiers = sorted({row['tier'] for row in series.rows})
    pairs = ', '.join(f'{series.pairs[kind]} {kind}' for kind in ('exact', 'late', 'other'))
    print(f'{PROG}: {len(series.rows)} ticks, tiers {tiers}, refused '
          f'{dict(series.rejected) or "none"}, pairs {pairs} -> {out}')
    if args.csv:
        write_csv(args.csv, series)
        print(f'{PROG}: {args.csv}')
    if args.plot:
        for path in series.plot(args.plot, title=Path(args.bag).name):
            print(f'{PROG}: {path}')
    return 0


def main(argv=None):
    """Console script ``ffm-analyze``."""
    raise SystemExit(run_cli(PROG, _run, argv))


if __name__ == '__main__':
    main()
