"""
The one parameter schema shared by config/*.yaml, the ROS nodes and the offline simulator.

Every parameter is declared once, with its default (the paper's value), unit,
description and validation rule: the table :data:`SCHEMA`, in two parts
(params/arm_and_law_parameters.py, params/run_parameters.py; one entry is a
params.parameter_spec.ParameterSpec).  ``config/paper.yaml`` is generated from this table
(``python -m cnf_fuzzy_ros.apps.parameter_file --write config/paper.yaml``,
:func:`render_parameter_file`) and a test checks that the file and the table agree.  The
ROS nodes declare their parameters from the same table, with descriptors carrying the
description and ranges.  The checks are params/checks.py and params/transport_rules.py,
the checked configuration params/config.py, reading files params/parameter_files.py.

The file layout is the ROS 2 parameter-file layout (``node: ros__parameters: ...``), so
one file serves ``--params-file`` and ``cnf_fuzzy_sim --config`` alike.
"""

from cnf_fuzzy_ros.params.arm_and_law_parameters import ARM_AND_LAW
from cnf_fuzzy_ros.params.run_parameters import RUN

#: Every parameter, in the order of config/paper.yaml.
SCHEMA = ARM_AND_LAW + RUN

SPECS = {spec.name: spec for spec in SCHEMA}


def defaults():
    """Return the paper arm's values as a flat ``{name: value}`` dict (fresh copies)."""
    return {spec.name: default_of(spec) for spec in SCHEMA}


def default_of(spec):
    """Return one parameter's paper value (a fresh list for a list or per-joint one)."""
    if isinstance(spec.default, list):
        return list(spec.default)
    return [spec.default] * 2 if spec.per_joint else spec.default


def specs_for(node):
    """Return the specs a given node declares (``node`` is one of the node names or 'sim')."""
    return [s for s in SCHEMA if node in s.nodes]


def yaml_value(value):
    """Return ``value`` as the parameter files write it (YAML flow style)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return value if value else "''"
    if isinstance(value, list):
        return '[' + ', '.join(yaml_value(v) for v in value) + ']'
    return repr(float(value)) if isinstance(value, float) else str(value)


def render_parameter_file():
    """Return the text of config/paper.yaml: every parameter, its unit and rule."""
    lines = [
        "# The paper's configuration (Section 3.1 with the errata readings of README).",
        '# Generated from cnf_fuzzy_ros/params/schema.py:',
        '#   python -m cnf_fuzzy_ros.apps.parameter_file --write config/paper.yaml',
        '# The same file serves --params-file for every node and --config for cnf_fuzzy_sim.',
        '/**:',
        '  ros__parameters:',
    ]
    group = None
    for spec in SCHEMA:
        head, _, leaf = spec.name.rpartition('.')
        if head != group:
            group = head
            if head:
                lines.append(f'    {head}:')
        indent = '      ' if head else '    '
        unit = f' [{spec.unit}]' if spec.unit else ''
        lines.append(f'{indent}# {spec.description}{unit}; rule: {spec.rule() or "any"}')
        lines.append(f'{indent}{leaf}: {yaml_value(spec.default)}')
    return '\n'.join(lines) + '\n'
