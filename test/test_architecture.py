"""The layers of docs/ARCHITECTURE.md, enforced: imports point one way, and none hides.

Each module of the project belongs to one unit; units are ranked, and a module may import
only from its own unit or from a unit of a lower rank. Our own modules are imported at the
top of a module, never inside a function (an import there would hide a cycle). Third-party
imports inside functions (rclpy, matplotlib, libsumo, ...) stay allowed: they keep the
optional parts optional.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ('ftc_contracts', 'arterial_ros', 'ftc_ros', 'sim_ros', 'ftc_eval')

#: (unit, rank, module prefixes); the first matching prefix wins, so the more specific
#: prefixes come first.
UNITS = (
    ('contracts', 0, ('ftc_contracts',)),
    ('arterial.calibration', 4, ('arterial_ros.calibration.', 'arterial_ros.calibration')),
    ('arterial.node', 4, ('arterial_ros.planner_node',)),
    ('arterial.core', 1, ('arterial_ros',)),
    ('agent', 1, ('ftc_ros.agent',)),
    ('baselines', 2, ('ftc_ros.baselines',)),
    ('registry', 4, ('ftc_ros.registry',)),
    ('training', 4, ('ftc_ros.training',)),
    ('ros', 5, ('ftc_ros.ros',)),
    ('envs', 5, ('ftc_ros.envs',)),        # Gymnasium / PettingZoo environments
    ('sim.tools', 5, ('sim_ros.cli',)),
    ('sim.node', 5, ('sim_ros.sim_node',)),
    ('sim', 3, ('sim_ros',)),
    ('evaluation', 6, ('ftc_eval',)),
    ('backends', 1, ('ftc_ros.backends',)),  # where the work units run: local or Ray
    ('package', 0, ('ftc_ros',)),          # ftc_ros/__init__.py only
)


def unit_of(module: str) -> tuple[str, int]:
    for name, rank, prefixes in UNITS:
        for prefix in prefixes:
            if module == prefix.rstrip('.') or module.startswith(prefix.rstrip('.') + '.'):
                return name, rank
    raise AssertionError(f'module {module} belongs to no unit of test_architecture.UNITS')


def project_modules() -> dict[str, Path]:
    modules = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob('*.py'):
            parts = list(path.relative_to(ROOT).with_suffix('').parts)
            if parts[-1] == '__init__':
                parts = parts[:-1]
            modules['.'.join(parts)] = path
    return modules


def imports(module: str, path: Path):
    """(imported module, line, inside a function) for each import of our packages."""
    tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
    is_package = path.name == '__init__.py'
    base = module.split('.') if is_package else module.split('.')[:-1]

    def visit(node, in_function: bool):
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    yield alias.name, child.lineno, in_function
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    root = base[:len(base) - child.level + 1]
                    target = '.'.join(root + ([child.module] if child.module else []))
                else:
                    target = child.module or ''
                if child.module is None or child.level:
                    # 'from . import x' may name submodules
                    for alias in child.names:
                        yield f'{target}.{alias.name}', child.lineno, in_function
                yield target, child.lineno, in_function
            yield from visit(child, inner)

    for target, line, in_function in visit(tree, False):
        if target.split('.')[0] in PACKAGES:
            yield target, line, in_function


@pytest.fixture(scope='module')
def edges():
    modules = project_modules()
    found = []
    for module, path in modules.items():
        for target, line, in_function in imports(module, path):
            # 'from pkg import name' where name is not a module: count the package
            while target not in modules and '.' in target:
                target = target.rsplit('.', 1)[0]
            if target in modules and target != module:
                found.append((module, target, f'{path.relative_to(ROOT)}:{line}', in_function))
    return found


def test_every_module_has_a_unit():
    for module in project_modules():
        unit_of(module)


def test_imports_point_down_the_layers(edges):
    wrong = []
    for src, dst, where, _ in edges:
        (su, sr), (du, dr) = unit_of(src), unit_of(dst)
        if su != du and dr >= sr:
            wrong.append(f'{where}: {src} ({su}, rank {sr}) imports {dst} ({du}, rank {dr})')
    assert not wrong, 'imports against the layers:\n' + '\n'.join(wrong)


def test_no_cycle_between_units(edges):
    graph: dict[str, set[str]] = {}
    for src, dst, _, _ in edges:
        su, du = unit_of(src)[0], unit_of(dst)[0]
        if su != du:
            graph.setdefault(su, set()).add(du)
    state: dict[str, int] = {}

    def visit(u, path):
        state[u] = 1
        for v in graph.get(u, ()):
            if state.get(v) == 1:
                raise AssertionError('cycle between units: ' + ' -> '.join(path + [u, v]))
            if v not in state:
                visit(v, path + [u])
        state[u] = 2

    for u in list(graph):
        if u not in state:
            visit(u, [])


def test_no_project_import_inside_a_function(edges):
    hidden = [f'{where}: {src} imports {dst} inside a function'
              for src, dst, where, in_function in edges if in_function]
    assert not hidden, '\n'.join(hidden)


def test_contracts_depend_on_nothing_of_ours(edges):
    outside = [f'{where}: {dst}' for src, dst, where, _ in edges
               if src.startswith('ftc_contracts') and not dst.startswith('ftc_contracts')]
    assert not outside
