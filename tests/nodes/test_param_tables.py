# SPDX-License-Identifier: Apache-2.0
"""The docs hold each node's parameter table exactly as ``ffm_dynamics.nodes.param_tables``
prints it from the declarations."""

import re
from pathlib import Path

import pytest

from ffm_dynamics.nodes.param_tables import TABLES, main

ROOT = Path(__file__).resolve().parents[2]
# Every node's table in docs/parameters.md.
DOCUMENT = dict.fromkeys(TABLES, ROOT / "docs" / "parameters.md")


def _block(node, text):
    found = re.search(rf"<!-- params:{node} -->\n(.*?)<!-- /params -->", text, re.S)
    return found.group(1).strip() if found else None


@pytest.mark.parametrize("node", sorted(TABLES))
def test_the_documented_table_is_the_generated_one(node, capsys):
    """Each document's block between its markers is the one the generator prints."""
    main([])
    printed = _block(node, capsys.readouterr().out)
    assert printed, f"the generator printed no block for {node}"
    documented = _block(node, DOCUMENT[node].read_text())
    assert documented is not None, (f"{DOCUMENT[node].name} lacks the block "
                                    f"<!-- params:{node} --> ... <!-- /params -->")
    assert documented == printed
