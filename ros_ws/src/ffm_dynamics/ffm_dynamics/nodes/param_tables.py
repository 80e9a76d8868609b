# SPDX-License-Identifier: Apache-2.0
"""The parameter tables of the docs, printed from the three nodes' declarations.

``python -m ffm_dynamics.nodes.param_tables`` prints each node's table between the markers
that docs/parameters.md holds it in. It lives beside the nodes so that it can import every
node's table without a node importing it back.
"""

import argparse

from ffm_dynamics.ros.params import DYNAMICS_NODE_PARAMETERS, markdown

from .controller_node import CONTROLLER_NODE_PARAMETERS
from .sim_node import SIM_NODE_PARAMETERS

__all__ = ['TABLES', 'main']

# Node name -> its table, in the order the docs show them.
TABLES = {
    'dynamics_node': DYNAMICS_NODE_PARAMETERS,
    'sim_node': SIM_NODE_PARAMETERS,
    'coordinated_controller': CONTROLLER_NODE_PARAMETERS,
}


def main(argv=None):
    """Print every node's parameter table between the docs' ``<!-- params:NODE -->`` markers."""
    parser = argparse.ArgumentParser(prog='python -m ffm_dynamics.nodes.param_tables',
                                     description=main.__doc__)
    parser.parse_args(argv)
    print('\n'.join(f'<!-- params:{node} -->\n{markdown(table)}<!-- /params -->\n'
                    for node, table in TABLES.items()), end='')


if __name__ == '__main__':
    main()
