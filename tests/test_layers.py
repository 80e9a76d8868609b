# SPDX-License-Identifier: Apache-2.0
"""The package's folders are its layers (docs/architecture.md), kept by reading the source.

Every module is found by walking the package, so a new module is covered without editing this
file; a new folder fails until it is given a layer here and in docs/architecture.md.

- The ROS-free folders import in a fresh interpreter in which ROS modules cannot be imported
  at all, and no import statement in them (module level or inside a function) names one.
- A module imports only modules of its own folder or of a lower layer.
- No import cycle among the package's modules (imports inside functions count: a cycle that
  only runs late is still a cycle of the code's dependencies).
"""

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'ros_ws' / 'src' / 'ffm_dynamics' / 'ffm_dynamics'

# Folder -> layer. A module may import its own folder and folders of a lower layer only;
# folders of one layer do not import each other.
LAYERS = {
    'core': 0,
    'runtime': 1, 'control': 1, 'sim': 1, 'figures': 1,
    'ros': 2,
    'nodes': 3, 'bag': 3,
    'demos': 4,
}
ROS_FREE = ('core', 'runtime', 'control', 'sim', 'figures')


def is_ros(name: str) -> bool:
    """A module of ROS 2: the client library, its interfaces, or any message package."""
    top = name.split('.')[0]
    return (top in ('rclpy', 'rosidl_runtime_py', 'rpyutils', 'builtin_interfaces', 'launch',
                    'launch_ros', 'rosgraph_msgs') or top.endswith('_msgs'))


def module_name(path: Path) -> str:
    parts = ('ffm_dynamics',) + path.relative_to(PACKAGE).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


MODULES = {module_name(path): path for path in sorted(PACKAGE.rglob('*.py'))}


def folder(module: str) -> str:
    """The layer folder of ``ffm_dynamics.<folder>...``; '' for the package's own __init__."""
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else ''


def imports(module: str) -> list[tuple[str, int]]:
    """``(imported module, line)`` for every import statement of ``module``, relative ones
    resolved; ``from X import name`` names the module ``X.name`` when that is a module."""
    path = MODULES[module]
    package = module if path.name == '__init__.py' else module.rpartition('.')[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')[:len(package.split('.')) - node.level + 1]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            named = [f'{target}.{alias.name}' for alias in node.names
                     if f'{target}.{alias.name}' in MODULES]
            found += [(name, node.lineno) for name in named] or [(target, node.lineno)]
    return found


def own_imports(module: str) -> list[tuple[str, int]]:
    return [(name, line) for name, line in imports(module)
            if name == 'ffm_dynamics' or name.startswith('ffm_dynamics.')]


def test_every_module_lives_in_a_folder_with_a_layer():
    for module in MODULES:
        where = folder(module)
        assert where == '' or where in LAYERS, (
            f'{module}: folder {where!r} has no layer: add it to LAYERS here and to '
            'docs/architecture.md')
        if where == '':
            assert module == 'ffm_dynamics', (
                f'{module}: a module beside the folders; put it in the folder of its layer')


@pytest.mark.parametrize('module', [m for m in MODULES if folder(m) in ROS_FREE])
def test_ros_free_modules_name_no_ros_module(module):
    named = [f'line {line}: {name}' for name, line in imports(module) if is_ros(name)]
    assert not named, f'{module} imports ROS: {named}'


def test_ros_free_modules_import_with_ros_banned():
    """Each ROS-free module imports in a fresh interpreter whose import system refuses every
    ROS module, so that nothing they pull in (ours or a third party's) needs ROS."""
    modules = sorted(m for m in MODULES if folder(m) in ROS_FREE)
    code = f'''
import importlib, importlib.abc, sys
sys.path.insert(0, {str(PACKAGE.parent)!r})
{inspect.getsource(is_ros)}
class Ban(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if is_ros(name):
            raise ImportError(f'ROS module {{name}} banned in a ROS-free module')
sys.meta_path.insert(0, Ban())
failed = []
for module in {modules!r}:
    try:
        importlib.import_module(module)
    except ImportError as error:
        failed.append(f'{{module}}: {{error}}')
print('\\n'.join(failed))
sys.exit(1 if failed else 0)
'''
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.parametrize('module', sorted(MODULES))
def test_no_module_imports_a_higher_layer_or_a_sibling_folder(module):
    mine = folder(module)
    for name, line in own_imports(module):
        theirs = folder(name)
        if mine == '' or theirs == mine:
            continue
        assert theirs in LAYERS and LAYERS[theirs] < LAYERS[mine], (
            f'{module} (line {line}) imports {name}: {mine!r} is layer {LAYERS[mine]}, '
            f'{theirs!r} layer {LAYERS.get(theirs)}; a module imports its own folder and '
            'lower layers only')


def test_no_import_cycle():
    graph = {module: sorted({name for name, _ in own_imports(module) if name in MODULES}
                            - {module})
             for module in MODULES}
    cycles = strongly_connected(graph)
    assert not cycles, 'import cycles: ' + '; '.join(' -> '.join(c) for c in cycles)


def strongly_connected(graph: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of more than one module."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in graph[node]:
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in graph:
        if node not in index:
            visit(node)
    return found


def test_the_cycle_finder_finds_a_cycle():
    """The finder itself, on a graph with one cycle of three and a tail."""
    graph = {'a': ['b'], 'b': ['c'], 'c': ['a', 'd'], 'd': []}
    assert strongly_connected(graph) == [['a', 'b', 'c']]
