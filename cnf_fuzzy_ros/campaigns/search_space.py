"""
A tuner's search space: schema parameters with ranges, read from YAML and checked first.

The file has one key, ``parameters``: a mapping of params.schema parameter names to
ranges (config/search_spaces/paper_arm.yaml), entries such as::

      control.alpha: {low: 1.0, high: 30.0, log: true, per_joint: true}
      fuzzy.gamma: {low: 1.0, high: 10000.0, log: true}
      control.accel_limit: {low: 10.0, high: 500.0, step: 10.0}
      fuzzy.structure: {choices: [paper, per_joint]}

A per-joint parameter (params.schema ``per_joint``) is either one value for every joint
(the default) or, with ``per_joint: true``, one Optuna parameter per joint, named
``NAME[i]``.  A list parameter of fixed length (params.schema ``length``: the five
``fuzzy.centers`` or ``fuzzy.theta_initial`` entries) is tuned with ``per_entry: true``,
one Optuna parameter per entry, ``NAME[k]``, each in the same range::

      fuzzy.theta_initial: {low: -50.0, high: 50.0, per_entry: true}

Every problem is a params.parameter_spec.ConfigError naming the entry and the rule, raised before
any trial runs.
"""

from dataclasses import dataclass
import math

from cnf_fuzzy_ros.params.checks import check_value
from cnf_fuzzy_ros.params.parameter_spec import ConfigError, CONTROLLER, PLANT
from cnf_fuzzy_ros.params.schema import SPECS
import yaml

RANGE_KEYS = frozenset({'low', 'high', 'log', 'step', 'per_joint', 'per_entry'})
CHOICE_KEYS = frozenset({'choices', 'per_joint'})


def tunable(spec):
    """
    Tell whether a tuner may vary a parameter: the controller's own, not the plant's.

    A tuned configuration changes the controller, never the experiment it is judged on:
    the arm, its torque limit, friction, reference, initial state and the metrics'
    settings stay as given.  So only parameters the controller node declares and the
    plant does not are tunable.
    """
    return CONTROLLER in spec.nodes and PLANT not in spec.nodes and not spec.read_only


@dataclass(frozen=True)
class Dimension:
    """One parameter of the space: a numeric range or a list of choices."""

    name: str
    low: float = None
    high: float = None
    log: bool = False
    step: float = None
    choices: tuple = None
    per_joint: bool = False
    #: entries of a list parameter tuned one by one (``per_entry: true``), else 0
    entries: int = 0

    def keys(self, n_joints):
        """Return the Optuna parameter names: NAME, or NAME[i] per joint or per entry."""
        count = n_joints if self.per_joint else self.entries
        return [f'{self.name}[{i}]' for i in range(count)] if count else [self.name]

    def value(self, params, n_joints):
        """Return the schema value from Optuna's ``params``: a number or a list."""
        values = [params[key] for key in self.keys(n_joints)]
        return values if self.per_joint or self.entries else values[0]

    def describe(self):
        """Return the range as one short text (for reports)."""
        where = ' per joint' if self.per_joint else ' per entry' if self.entries else ''
        if self.choices is not None:
            return f'one of {", ".join(map(str, self.choices))}{where}'
        scale = ', log' if self.log else ''
        step = f', step {self.step:g}' if self.step else ''
        return f'[{self.low:g}, {self.high:g}]{scale}{step}{where}'

    def as_dict(self):
        """Return the entry as it would be written in the YAML file."""
        if self.choices is not None:
            entry = {'choices': list(self.choices)}
        else:
            entry = {'low': self.low, 'high': self.high, 'log': self.log}
            if self.step:
                entry['step'] = self.step
        if self.per_joint:
            entry['per_joint'] = True
        if self.entries:
            entry['per_entry'] = True
        return entry


def _number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)


def _dimension(name, entry):
    """Return the Dimension of one YAML entry; raise ConfigError on its first problem."""
    where = f"search space entry '{name}'"
    spec = SPECS.get(name)
    if spec is None:
        raise ConfigError([f'{where}: unknown parameter (not in params/schema.py)'])
    if not tunable(spec):
        raise ConfigError([f"{where}: cannot be tuned (only the controller's own parameters "
                           'are: not the plant, reference, metrics or node settings)'])
    if not isinstance(entry, dict):
        raise ConfigError([f'{where}: must be a mapping {{low, high, log}} or {{choices}}'])
    per_joint = entry.get('per_joint', False)
    if not isinstance(per_joint, bool):
        raise ConfigError([f'{where}: per_joint = {per_joint!r}: must be true or false'])
    if per_joint and not spec.per_joint:
        raise ConfigError([f'{where}: per_joint: true, but the parameter is not per joint'])
    if per_joint and name == 'control.lyapunov_q':
        raise ConfigError([f'{where}: per_joint: true is not supported (tune one number q '
                           'for Q = q I)'])
    if 'choices' in entry:
        unknown = set(entry) - CHOICE_KEYS
        if unknown:
            raise ConfigError([f"{where}: {', '.join(sorted(unknown))} not allowed with "
                               'choices (choices and per_joint only)'])
        choices = entry['choices']
        if not isinstance(choices, list) or not choices:
            raise ConfigError([f'{where}: choices must be a non-empty list'])
        for choice in choices:
            problem = check_value(name, choice)
            if problem:
                raise ConfigError([f'{where}: choice {choice!r} breaks the schema rule '
                                   f'({spec.rule() or "any"}): {problem}'])
        return Dimension(name, choices=tuple(choices), per_joint=per_joint)
    unknown = set(entry) - RANGE_KEYS
    if unknown:
        raise ConfigError([f"{where}: unknown key {', '.join(sorted(unknown))} (allowed: "
                           'low, high, log, step, per_joint, or choices)'])
    per_entry = entry.get('per_entry', False)
    if not isinstance(per_entry, bool):
        raise ConfigError([f'{where}: per_entry = {per_entry!r}: must be true or false'])
    if per_entry and not spec.length:
        raise ConfigError([f'{where}: per_entry: true, but the parameter is not a list of '
                           'fixed length (only such lists, e.g. fuzzy.theta_initial)'])
    if spec.kind.rstrip('[]') != 'float' or (spec.length and not per_entry):
        raise ConfigError([f'{where}: a {spec.kind} parameter has no numeric range '
                           '(give choices' + (', or per_entry: true for one range per entry'
                                              if spec.length else '') + ')'])
    for key in ('low', 'high'):
        if key not in entry:
            raise ConfigError([f'{where}: {key} missing (a range needs low and high)'])
        if not _number(entry[key]):
            raise ConfigError([f'{where}: {key} = {entry[key]!r}: must be a finite number'])
    low, high = float(entry['low']), float(entry['high'])
    if not low < high:
        raise ConfigError([f'{where}: empty range: low {low:g} must be < high {high:g}'])
    log = entry.get('log', False)
    if not isinstance(log, bool):
        raise ConfigError([f'{where}: log = {log!r}: must be true or false'])
    if log and not low > 0:
        raise ConfigError([f'{where}: log scale needs low > 0 (low is {low:g})'])
    step = entry.get('step')
    if step is not None:
        if not _number(step) or not step > 0:
            raise ConfigError([f'{where}: step = {step!r}: must be a number > 0'])
        if log:
            raise ConfigError([f'{where}: step and log cannot be combined (Optuna)'])
    for key, value in (('low', low), ('high', high)):
        problem = check_value(name, [value] * spec.length if per_entry else value)
        if problem:
            raise ConfigError([f'{where}: {key} {value:g} breaks the schema rule '
                               f'({spec.rule()}): {problem}'])
    return Dimension(name, low, high, log, float(step) if step else None,
                     per_joint=per_joint, entries=spec.length if per_entry else 0)


class SearchSpace:
    """The checked dimensions of a search space, and how a trial samples them."""

    def __init__(self, dimensions, source=''):
        self.dimensions = tuple(dimensions)
        self.source = source

    @classmethod
    def from_dict(cls, document, source='search space'):
        """Check a parsed YAML document; raise ConfigError (one line) on its first problem."""
        if not isinstance(document, dict) or set(document) != {'parameters'}:
            raise ConfigError([f'{source}: expected one mapping "parameters: {{NAME: range}}"'])
        parameters = document['parameters']
        if not isinstance(parameters, dict) or not parameters:
            raise ConfigError([f'{source}: parameters must be a non-empty mapping of schema '
                               'names to ranges'])
        return cls([_dimension(str(name), entry) for name, entry in parameters.items()],
                   source)

    @classmethod
    def from_yaml(cls, path):
        """Read and check a search-space file."""
        try:
            with open(path, encoding='utf-8') as stream:
                document = yaml.safe_load(stream)
        except OSError as error:
            raise ConfigError([f'search space {path}: cannot read it ({error.strerror})']) \
                from None
        except yaml.YAMLError as error:
            first = str(error).splitlines()[0]
            raise ConfigError([f'search space {path}: not valid YAML ({first})']) from None
        return cls.from_dict(document, f'search space {path}')

    @property
    def names(self):
        """Return the schema names of the dimensions, in file order."""
        return tuple(d.name for d in self.dimensions)

    def suggest(self, trial, n_joints):
        """
        Sample one point with an Optuna trial; return its schema overrides.

        A per-joint dimension with ``per_joint: true`` gives a list of ``n_joints``
        values (Optuna parameters ``NAME[0]`` ... ``NAME[n-1]``), one with ``per_entry:
        true`` a list of its parameter's length; otherwise one value, which the schema
        applies to every joint.
        """
        params = {}
        for dim in self.dimensions:
            for key in dim.keys(n_joints):
                params[key] = _suggest_one(trial, dim, key)
        return {dim.name: dim.value(params, n_joints) for dim in self.dimensions}

    def as_dict(self):
        """Return the space as its YAML document (for the results JSON)."""
        return {'parameters': {d.name: d.as_dict() for d in self.dimensions}}

    def point_of(self, values, n_joints, where='--enqueue'):
        """
        Return the Optuna parameters of the point that ``values`` hold.

        The inverse of :meth:`suggest`; ConfigError naming ``where`` for a value off the
        space.  ``values``: schema name -> value as a parameter file gives it (every
        dimension's name present).  One value for both joints (no ``per_joint``) must be
        one number, a list of equal entries, or q times the identity (``lyapunov_q``).
        """
        params = {}
        for dim in self.dimensions:
            value, keys = values[dim.name], dim.keys(n_joints)
            if len(keys) == 1 and isinstance(value, (list, tuple)):
                one = _one_number(value)
                if one is None:
                    raise ConfigError([f'{where}: {dim.name} = {list(value)}: the space has '
                                       'one value for it (rule: equal entries, or q times '
                                       'the identity)'])
                value = one
            entries = list(value) if len(keys) > 1 else [value]
            for key, entry in zip(keys, entries):
                inside = entry in dim.choices if dim.choices is not None else \
                    dim.low <= entry <= dim.high
                if not inside:
                    raise ConfigError([f'{where}: {key} = {entry!r} is off the search space '
                                       f'({dim.describe()})'])
                params[key] = entry
        return params


def _one_number(value):
    """Return q of a list of equal entries or of a flattened q * identity, else None."""
    if len(set(value)) == 1:
        return value[0]
    size = math.isqrt(len(value))
    if size * size != len(value):
        return None
    diagonal = {value[i * size + i] for i in range(size)}
    off = [value[i * size + j] for i in range(size) for j in range(size) if i != j]
    return diagonal.pop() if len(diagonal) == 1 and not any(off) else None


def _suggest_one(trial, dim, key):
    if dim.choices is not None:
        return trial.suggest_categorical(key, list(dim.choices))
    return trial.suggest_float(key, dim.low, dim.high, log=dim.log, step=dim.step)
