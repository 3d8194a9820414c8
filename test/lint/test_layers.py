"""
The package's layers: import arrows run only down, and no module reaches into another.

The import graph is read from the sources (ast), every import counted, those inside
functions too.  The contracts:

- no cycle between modules, none between subpackages;
- a module imports only from its own layer and the layers before it in LAYERS;
- nothing imports report/ but REPORT_USERS;
- only RCLPY_USERS import rclpy or a ROS message package;
- no module takes another module's private name: no ``from x import _name``, no
  private module path (``optuna.storages._rdb``), no ``x._name`` on an imported module
  or an attribute this module does not define itself;
- nothing inside the package imports the package's own facade (cnf_fuzzy_ros/__init__).

The tests of the checker itself build a small package with one wrong arrow each.
"""

import ast
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGE = 'cnf_fuzzy_ros'

#: The layers, lowest first: a module imports from its own layer and those before it.
LAYERS = ('params', 'model', 'control', 'evaluation', 'sim', 'wire', 'safety', 'bags',
          'ros', 'orchestration', 'campaigns', 'report', 'benchmarks', 'apps')
#: The layers that may import report/ (besides report/ itself).
REPORT_USERS = ('apps', 'benchmarks')
#: The layers that may import rclpy and the ROS message packages.
RCLPY_USERS = ('ros', 'orchestration')


def is_ros_package(module):
    """Tell whether ``module`` needs rclpy's world: rclpy, rosidl, a message package."""
    top = module.split('.')[0]
    return top == 'rclpy' or top.startswith('rosidl') or top.endswith(
        ('_msgs', '_srvs', '_interfaces'))


def is_private(name):
    return name.startswith('_') and not (name.startswith('__') and name.endswith('__'))


class Module:
    """One module of the package: its dotted name, file, layer and parsed source."""

    def __init__(self, root, path):
        relative = os.path.relpath(path, root)[:-3].split(os.sep)
        self.is_package = relative[-1] == '__init__'
        if self.is_package:
            relative = relative[:-1]
        self.name = '.'.join(relative)
        self.path = os.path.relpath(path, root)
        self.layer = relative[1] if len(relative) > 1 else None
        with open(path, encoding='utf-8') as stream:
            self.tree = ast.parse(stream.read(), path)


def package_modules(root=ROOT, package=PACKAGE):
    """Return {dotted name: Module} of every module below ``root/package``."""
    modules = {}
    for directory, dirs, files in os.walk(os.path.join(root, package)):
        dirs[:] = sorted(d for d in dirs if d != '__pycache__')
        for name in sorted(files):
            if name.endswith('.py'):
                module = Module(root, os.path.join(directory, name))
                modules[module.name] = module
    return modules


def _absolute(module, node):
    """Return the absolute module an ImportFrom names (relative ones resolved)."""
    if not node.level:
        return node.module or ''
    base = module.name.split('.')
    if not module.is_package:
        base = base[:-1]
    base = base[:len(base) - node.level + 1]
    return '.'.join(base + ([node.module] if node.module else []))


def imports(module, modules):
    """
    Yield (line, imported module, names) for every import of ``module``.

    ``from p.q import r``: the module p.q.r when it is one, else p.q with names [r].
    """
    for node in ast.walk(module.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, []
        elif isinstance(node, ast.ImportFrom):
            source = _absolute(module, node)
            names = []
            for alias in node.names:
                if f'{source}.{alias.name}' in modules:
                    yield node.lineno, f'{source}.{alias.name}', []
                else:
                    names.append(alias.name)
            if names:
                yield node.lineno, source, names


def graph(modules):
    """Return {module: {imported package module: first line}} (self-imports left out)."""
    edges = {}
    for name, module in modules.items():
        out = edges.setdefault(name, {})
        for line, target, _ in imports(module, modules):
            if target in modules and target != name:
                out.setdefault(target, line)
    return edges


def cycles(edges):
    """Return the strongly connected components of more than one node (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []
    counter = [0]

    def visit(node):
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for target in edges.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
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

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return found


def layer_edges(modules, edges):
    """Return {layer: {layer it imports: (module, imported module, line)}}."""
    out = {}
    for name, targets in edges.items():
        source = modules[name].layer
        for target, line in targets.items():
            layer = modules[target].layer
            if source and layer and layer != source:
                out.setdefault(source, {}).setdefault(layer, (name, target, line))
    return out


def where(modules, name, line):
    return f'{modules[name].path}:{line}'


def module_cycle_problems(modules):
    edges = graph(modules)
    problems = []
    for component in cycles(edges):
        arrows = [f'{a} -> {b} ({where(modules, a, edges[a][b])})'
                  for a in component for b in component if b in edges[a]]
        problems.append('; '.join(arrows))
    return problems


def layer_cycle_problems(modules):
    edges = layer_edges(modules, graph(modules))
    found = cycles({layer: set(targets) for layer, targets in edges.items()})
    problems = []
    for component in found:
        arrows = [f'{a}/ -> {b}/ ({where(modules, edges[a][b][0], edges[a][b][2])})'
                  for a in component for b in component if b in edges.get(a, {})]
        problems.append('; '.join(arrows))
    return problems


def order_problems(modules, layers=LAYERS):
    problems = []
    for name, targets in graph(modules).items():
        source = modules[name].layer
        for target, line in targets.items():
            layer = modules[target].layer
            if source is None or layer is None or layer == source:
                continue
            if source not in layers or layer not in layers:
                continue   # test_every_subpackage_is_a_layer names them
            if layers.index(layer) > layers.index(source):
                problems.append(f'{where(modules, name, line)}: {name} imports {target}: '
                                f'{source}/ is below {layer}/ in LAYERS')
    return problems


def report_problems(modules, users=REPORT_USERS):
    problems = []
    for name, targets in graph(modules).items():
        source = modules[name].layer
        for target, line in targets.items():
            if modules[target].layer == 'report' and source not in users + ('report',):
                problems.append(f'{where(modules, name, line)}: {name} imports {target}: '
                                f'only {", ".join(users)} import report/')
    return problems


def rclpy_problems(modules, users=RCLPY_USERS):
    problems = []
    for name, module in modules.items():
        if module.layer in users:
            continue
        for line, target, _ in imports(module, modules):
            if is_ros_package(target):
                problems.append(f'{where(modules, name, line)}: {name} imports {target}: '
                                f'only {", ".join(users)} import rclpy and ROS messages')
    return problems


def _defined_attributes(tree):
    """Names this module defines: functions, classes, assignments, attributes it sets."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, (ast.Store, ast.Del)):
            names.add(node.attr)
        elif isinstance(node, ast.arg):
            names.add(node.arg)
        elif isinstance(node, ast.keyword) and node.arg:
            names.add(node.arg)   # a dataclass field or a keyword given by this module
    return names


def private_problems(modules):
    problems = []
    for name, module in modules.items():
        imported = set()
        for line, target, names in imports(module, modules):
            parts = target.split('.')
            if any(is_private(part) for part in parts):
                problems.append(f'{where(modules, name, line)}: {name} imports {target}, '
                                'a private module')
            for taken in names:
                if is_private(taken):
                    problems.append(f'{where(modules, name, line)}: {name} takes {taken} '
                                    f'from {target}')
        for node in ast.walk(module.tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for alias in node.names:
                    imported.add(alias.asname or alias.name.split('.')[0])
        own = _defined_attributes(module.tree)
        for node in ast.walk(module.tree):
            if not (isinstance(node, ast.Attribute) and is_private(node.attr)):
                continue
            base = node.value
            if isinstance(base, ast.Name) and base.id in ('self', 'cls'):
                continue
            if isinstance(base, ast.Name) and base.id in imported:
                problems.append(f'{where(modules, name, node.lineno)}: {name} reads '
                                f"{base.id}.{node.attr}, another module's private name")
            elif node.attr not in own:
                problems.append(f'{where(modules, name, node.lineno)}: {name} reads '
                                f'.{node.attr}, a private attribute it does not define')
    return problems


def facade_problems(modules, package=PACKAGE):
    problems = []
    for name, module in modules.items():
        if name == package:
            continue
        for line, target, names in imports(module, modules):
            if target == package and names:
                problems.append(f'{where(modules, name, line)}: {name} imports '
                                f'{", ".join(names)} from the package facade')
    return problems


MODULES = package_modules()


def _fail(problems, what):
    assert not problems, f'{len(problems)} {what}:\n' + '\n'.join(problems)


@pytest.mark.linter
def test_every_subpackage_is_a_layer():
    found = sorted({m.layer for m in MODULES.values() if m.layer})
    assert found == sorted(LAYERS), (
        f'subpackages not in LAYERS: {sorted(set(found) - set(LAYERS))}; '
        f'layers without a subpackage: {sorted(set(LAYERS) - set(found))}')


@pytest.mark.linter
def test_no_module_imports_another_that_imports_it_back():
    _fail(module_cycle_problems(MODULES), 'import cycle(s) between modules')


@pytest.mark.linter
def test_no_subpackage_imports_another_that_imports_it_back():
    _fail(layer_cycle_problems(MODULES), 'import cycle(s) between subpackages')


@pytest.mark.linter
def test_imports_run_down_the_layers():
    _fail(order_problems(MODULES), 'import(s) against the layer order')


@pytest.mark.linter
def test_only_the_apps_and_the_benchmarks_import_report():
    _fail(report_problems(MODULES), 'import(s) of report/')


@pytest.mark.linter
def test_only_ros_and_orchestration_import_rclpy():
    _fail(rclpy_problems(MODULES), 'import(s) of rclpy or ROS messages')


@pytest.mark.linter
def test_no_module_takes_another_modules_private_names():
    _fail(private_problems(MODULES), "use(s) of another module's private names")


@pytest.mark.linter
def test_nothing_inside_the_package_imports_its_facade():
    _fail(facade_problems(MODULES), 'import(s) of the facade')


# ---- the checker catches each kind of wrong arrow ---------------------------------------

def _package(root, files):
    """Write a small ``pkg`` with ``files`` ({path below pkg/: source}); return its modules."""
    for path, text in {'__init__.py': '', **files}.items():
        full = root / 'pkg' / path
        full.parent.mkdir(parents=True, exist_ok=True)
        (full.parent / '__init__.py').touch()
        full.write_text(text)
    return package_modules(str(root), 'pkg')


GOOD = {'control/law.py': 'from pkg.params import schema\n',
        'params/schema.py': 'X = 1\n',
        'report/figures.py': 'from pkg.control.law import *\n'}
LOW_TO_HIGH = ('params', 'control', 'report', 'apps')


def test_the_checker_passes_a_package_without_wrong_arrows(tmp_path):
    modules = _package(tmp_path, GOOD)
    assert not module_cycle_problems(modules)
    assert not layer_cycle_problems(modules)
    assert not order_problems(modules, LOW_TO_HIGH)
    assert not report_problems(modules)
    assert not private_problems(modules)


def test_the_checker_finds_a_back_import_into_report_inside_a_function(tmp_path):
    modules = _package(tmp_path, {**GOOD, 'control/law.py': (
        'def draw():\n    from pkg.report import figures\n    return figures\n')})
    assert layer_cycle_problems(modules) == [
        'control/ -> report/ (pkg/control/law.py:2); report/ -> control/ '
        '(pkg/report/figures.py:1)']
    assert module_cycle_problems(modules) == [
        'pkg.control.law -> pkg.report.figures (pkg/control/law.py:2); '
        'pkg.report.figures -> pkg.control.law (pkg/report/figures.py:1)']
    assert order_problems(modules, LOW_TO_HIGH) == [
        'pkg/control/law.py:2: pkg.control.law imports pkg.report.figures: control/ is '
        'below report/ in LAYERS']
    assert report_problems(modules) == [
        'pkg/control/law.py:2: pkg.control.law imports pkg.report.figures: only apps, '
        'benchmarks import report/']


def test_the_checker_finds_rclpy_below_ros(tmp_path):
    modules = _package(tmp_path, {'sim/plant.py': 'import rclpy\n',
                                  'ros/node.py': 'import rclpy\nfrom std_msgs.msg import X\n',
                                  'sim/wire.py': 'from sensor_msgs.msg import JointState\n'})
    assert rclpy_problems(modules) == [
        'pkg/sim/plant.py:1: pkg.sim.plant imports rclpy: only ros, orchestration import '
        'rclpy and ROS messages',
        'pkg/sim/wire.py:1: pkg.sim.wire imports sensor_msgs.msg: only ros, orchestration '
        'import rclpy and ROS messages']


def test_the_checker_finds_private_names_taken_across_modules(tmp_path):
    modules = _package(tmp_path, {
        'params/schema.py': '_SECRET = 1\n\n\nclass C:\n    def __init__(self):\n'
                            '        self._mine = 1\n\n    def f(self, other):\n'
                            '        return other._mine\n',
        'control/law.py': 'from pkg.params.schema import _SECRET\nfrom pkg.params import '
                          'schema\nfrom optuna.storages._rdb import models\n\n\n'
                          'def f(c, study):\n    return schema._SECRET, c._mine, '
                          'study._storage\n'})
    assert private_problems(modules) == [
        'pkg/control/law.py:1: pkg.control.law takes _SECRET from pkg.params.schema',
        'pkg/control/law.py:3: pkg.control.law imports optuna.storages._rdb, a private '
        'module',
        "pkg/control/law.py:7: pkg.control.law reads schema._SECRET, another module's "
        'private name',
        'pkg/control/law.py:7: pkg.control.law reads ._mine, a private attribute it does '
        'not define',
        'pkg/control/law.py:7: pkg.control.law reads ._storage, a private attribute it does '
        'not define']
