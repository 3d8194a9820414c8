"""
Distributions of model error (model.model_error.ModelError) for Monte Carlo and tuning.

A YAML mapping of ModelError field -> one distribution, e.g.::

    inertia_scale: {uniform: [0.8, 1.2]}
    viscous_scale: {uniform: [0.5, 1.5]}
    position_noise: {constant: 0.001}
    initial_position_offset: {normal: [0.0, 0.01]}

Kinds: ``constant: value``, ``uniform: [low, high]``, ``loguniform: [low, high]``
(low > 0) and ``normal: [mean, std]`` (only for the offsets: every other field has a
lower bound that a normal law would cross).  An offset's distribution is drawn once
per joint, independently; so is a per-joint scale's (model_error.PER_JOINT_SCALES) given
``per_joint: true`` beside its kind, e.g. ``inertia_scale: {uniform: [0.8, 1.2],
per_joint: true}``; without it one value serves every joint, as before.
``measurement_delay`` takes ``constant: d`` with an integer d >= 0 [ticks].  A field left
out keeps its 'no error' value.

Sampling: run i (0-based, counted over the whole campaign) draws from
``numpy.random.default_rng([seed, i])``, field by field in ModelError's field order,
one value per field (n for an offset or a per-joint field; none for a constant), then
its noise seed ``integers(0, 2**63)``; so any chunk of runs gets the same samples
whatever the chunking or the number of workers.
"""

from dataclasses import fields
import math

from cnf_fuzzy_ros.model.model_error import ModelError, NOISES, NON_NEGATIVE_SCALES, OFFSETS
from cnf_fuzzy_ros.model.model_error import PER_JOINT_SCALES, POSITIVE_SCALES
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
import numpy as np
import yaml

__all__ = ['ModelErrorDistribution']

#: kind -> number of parameters
KINDS = {'constant': 1, 'uniform': 2, 'loguniform': 2, 'normal': 2}
#: ModelError fields a distribution may give, in the order they are drawn.
FIELDS = tuple(f.name for f in fields(ModelError) if f.name != 'seed')


def _field_rule(name):
    """Return (lower bound, strict) of a field's values, or None for an offset."""
    if name in POSITIVE_SCALES:
        return 0.0, True
    if name in NON_NEGATIVE_SCALES + NOISES:
        return 0.0, False
    return None


def _check(name, spec):
    """Return (kind, parameters) of one field's distribution, or a one-line problem."""
    where = f'model error distribution {name!r}'
    if name not in FIELDS:
        return f'{where}: unknown field (rule: one of {", ".join(FIELDS)})'
    if not isinstance(spec, dict):
        return (f'{where} = {spec!r}: must be a mapping of one kind to its parameters, '
                f'e.g. {{uniform: [0.8, 1.2]}} (kinds: {", ".join(KINDS)})')
    spec = dict(spec)
    per_joint = spec.pop('per_joint', False)
    if not isinstance(per_joint, bool):
        return f'{where}: per_joint = {per_joint!r} (rule: true or false)'
    if per_joint and name not in PER_JOINT_SCALES:
        return (f'{where}: per_joint (rule: only for {", ".join(PER_JOINT_SCALES)}; the '
                'offsets are always per joint)')
    if len(spec) != 1:
        return (f'{where} = {spec!r}: must be a mapping of one kind to its parameters, '
                f'e.g. {{uniform: [0.8, 1.2]}} (kinds: {", ".join(KINDS)})')
    (kind, params), = spec.items()
    if kind not in KINDS:
        return f'{where}: unknown distribution {kind!r} (rule: one of {", ".join(KINDS)})'
    values = params if isinstance(params, (list, tuple)) else [params]
    if len(values) != KINDS[kind]:
        shape = {'constant': 'value', 'uniform': '[low, high]',
                 'loguniform': '[low, high]', 'normal': '[mean, std]'}[kind]
        return (f'{where}: {kind} takes {KINDS[kind]} parameter(s) {shape}, got '
                f'{len(values)}')
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return f'{where}: {kind} parameters {params!r} must be numbers'
    if name == 'measurement_delay' and (kind != 'constant' or not isinstance(values[0], int)
                                        or values[0] < 0):
        return (f'{where}: {kind} {params!r} (rule: constant: an integer >= 0, the delay in '
                'ticks)')
    values = [float(v) for v in values]
    if not all(math.isfinite(v) for v in values):
        return f'{where}: {kind} parameters {values} must be finite'
    rule = _field_rule(name)
    if kind in ('uniform', 'loguniform') and values[0] > values[1]:
        return f'{where}: {kind} low {values[0]:g} > high {values[1]:g} (rule: low <= high)'
    if kind == 'loguniform' and values[0] <= 0.0:
        return f'{where}: loguniform low {values[0]:g} must be > 0'
    if kind == 'normal':
        if values[1] < 0.0:
            return f'{where}: normal std {values[1]:g} must be >= 0'
        if rule is not None:
            return (f'{where}: normal is unbounded and this field must be '
                    f'{">" if rule[1] else ">="} {rule[0]:g} (rule: normal only for '
                    f'{" and ".join(OFFSETS)}; use uniform or loguniform)')
    if rule is not None and kind != 'normal':
        low = values[0]
        bound, strict = rule
        if low < bound or (strict and low == bound):
            return (f'{where}: {kind} reaches {low:g}, the field must be '
                    f'{">" if strict else ">="} {bound:g}')
    return kind, values, per_joint


class ModelErrorDistribution:
    """Independent distributions of ModelError fields; see the module docstring."""

    def __init__(self, spec):
        self.spec = dict(spec)   # field -> (kind, parameters, per_joint), checked

    @classmethod
    def from_dict(cls, mapping):
        """Check a field -> {kind: parameters} mapping; ConfigError lists every problem."""
        if mapping is None:
            mapping = {}
        if not isinstance(mapping, dict):
            raise ConfigError([f'model error distribution: expected a mapping of field -> '
                               f'distribution, got {type(mapping).__name__}'])
        problems, spec = [], {}
        for name, value in mapping.items():
            checked = _check(str(name), value)
            if isinstance(checked, str):
                problems.append(checked)
            else:
                spec[str(name)] = checked
        if problems:
            raise ConfigError(problems)
        return cls(spec)

    @classmethod
    def from_yaml(cls, path):
        """Read and check a YAML file of field -> distribution (see the module docstring)."""
        try:
            with open(path, encoding='utf-8') as stream:
                mapping = yaml.safe_load(stream)
        except OSError as error:
            raise ConfigError([f'model error distribution {path}: cannot be read '
                               f'({error.strerror})']) from None
        except yaml.YAMLError as error:
            reason = ' '.join(str(error).split())
            raise ConfigError([f'model error distribution {path}: not valid YAML '
                               f'({reason})']) from None
        return cls.from_dict(mapping)

    def as_dict(self):
        """Return the distributions as the JSON-ready mapping :meth:`from_dict` reads."""
        return {name: {kind: values[0] if kind == 'constant' else list(values),
                       **({'per_joint': True} if per_joint else {})}
                for name, (kind, values, per_joint) in self.spec.items()}

    def sample(self, seed, runs, start=0, n_joints=2):
        """
        Return ModelErrors of runs start .. start + runs - 1 (run i: default_rng([seed, i])).

        ``n_joints`` is the length of the offsets.
        """
        return [self.sample_one(seed, i, n_joints) for i in range(start, start + runs)]

    def sample_one(self, seed, index, n_joints=2):
        """Return the ModelError of run ``index`` of the campaign seeded ``seed``."""
        rng = np.random.default_rng([int(seed), int(index)])
        values = {}
        for name in FIELDS:
            if name not in self.spec:
                continue
            kind, params, per_joint = self.spec[name]
            size = n_joints if name in OFFSETS or per_joint else None
            if name == 'measurement_delay':
                values[name] = int(params[0])
                continue
            if kind == 'constant':
                drawn = np.full(n_joints, params[0]) if size else params[0]
            elif kind == 'uniform':
                drawn = rng.uniform(params[0], params[1], size)
            elif kind == 'loguniform':
                drawn = np.exp(rng.uniform(math.log(params[0]), math.log(params[1]), size))
            else:
                drawn = rng.normal(params[0], params[1], size)
            values[name] = tuple(float(v) for v in drawn) if size else float(drawn)
        values['seed'] = int(rng.integers(0, 2 ** 63))
        return ModelError(**values)
