"""
The outputs of an identification: the ROS 2 parameter file, the JSON report, the summary.

From a model.identification.Identification: the parameter file the controller takes
(``/**: ros__parameters: model: armature, viscous_friction, coulomb_friction``, the
layout of config/*.yaml) with a header naming the command, the bag and, per joint and
parameter, the estimate with its standard error, the condition number and the residual;
the same as a JSON document; and the lines printed on stdout.  An estimate below 0 is
written as 0 (the schema's rule) and the header says so.
"""

import math

from cnf_fuzzy_ros.evaluation.provenance import machine_block
from cnf_fuzzy_ros.model.identification import DRIVE
import numpy as np

__all__ = ['parameter_file_text', 'report_document', 'summary_lines', 'written_values']


def _number(value, digits=6):
    return f'{value:g}' if not math.isfinite(value) else f'{value:.{digits}g}'


def written_values(result):
    """Return ({schema parameter: per-joint list}, [(joint, name) written as 0])."""
    values, clipped = {}, []
    for name, parameter, _ in DRIVE:
        row = []
        for joint, value in zip(result.joints, result.drive[name]):
            if value < 0.0:
                clipped.append((joint, name))
            row.append(max(0.0, float(value)))
        values[parameter] = row
    return values, clipped


def _joint_lines(result):
    lines = []
    for i, joint in enumerate(result.joints):
        fit = result.joint_fits[i]
        parts = [f'{name} {_number(result.drive[name][i])} +- '
                 f'{_number(result.drive_std_error[name][i], 2)} {unit}'
                 for name, _, unit in DRIVE]
        lines.append(f'{joint}: ' + ', '.join(parts))
        lines.append(f'  condition number {_number(fit.condition, 3)}, residual '
                     f'{_number(fit.residual_rms, 3)} N*m RMS '
                     f'({_number(100 * fit.residual_relative, 3)} % of the torque), '
                     f'{fit.samples} of {result.samples} samples')
    return lines


def _stacked_lines(result):
    if result.stacked is None:
        return []
    inertial = result.inertial
    return [f'with the inertial parameters (--inertial): {len(inertial["names"])} identified, '
            f'{len(inertial["unidentifiable"])} kept at the URDF\'s value (the JSON report '
            f'lists both); stacked condition number {_number(result.stacked.condition, 3)}, '
            f'relative residual {_number(100 * result.stacked.residual_relative, 3)} %']


def summary_lines(result, torque_source):
    """Return the lines printed on stdout: per joint the estimates, cond and residual."""
    head = (f'{len(result.joints)} joints, {result.samples} joint states at '
            f'{_number(result.dt)} s, torque from the {torque_source}, filter window '
            f'{result.window} samples')
    return [head] + _joint_lines(result) + _stacked_lines(result)


def parameter_file_text(result, command, bag, urdf, torque_source):
    """Return the ROS 2 parameter file of the identified drive, with its header."""
    values, clipped = written_values(result)
    header = [
        "Nominal drive identified from a bag (docs/identification.md), for the controller's",
        'model.armature, model.viscous_friction, model.coulomb_friction:',
        f'  {command}',
        f'bag: {bag}; URDF: {urdf}; torque from the {torque_source}',
        f'joints, in the order of every list: {", ".join(result.joints)}',
        'model (model/identification.py, Eq. (I1)): tau_i = [M(q) qddot + C qdot + G]_i',
        '  + armature_i qddot_i + viscous_i qdot_i + coulomb_i sgn(qdot_i)',
        'estimate +- standard error; condition number of the column-scaled regressor '
        f'(refused above {_number(result.max_condition)}); residual:',
    ] + ['  ' + line for line in _joint_lines(result)] + _stacked_lines(result)
    if clipped:
        header.append('written as 0, the least the schema allows (>= 0), for the negative '
                      'estimates of ' + ', '.join(f'{joint} {name}' for joint, name in clipped))
    lines = ['# ' + line if line else '#' for line in header]
    lines += ['/**:', '  ros__parameters:', '    model:']
    for parameter, row in values.items():
        leaf = parameter.split('.', 1)[1]
        lines.append(f'      {leaf}: [{", ".join(repr(v) for v in row)}]')
    return '\n'.join(lines) + '\n'


def _finite(value):
    return float(value) if math.isfinite(value) else None


def _floats(array):
    return [_finite(v) for v in np.asarray(array, dtype=float)]


def report_document(result, command, bag, urdf, torque_source, out):
    """Return the JSON report: every estimate with its standard error, cond and residual."""
    values, clipped = written_values(result)
    document = {
        'command': command, 'machine': machine_block(), 'bag': bag, 'urdf': urdf,
        'parameter_file': out, 'torque_source': torque_source, 'joints': list(result.joints),
        'samples': result.samples, 'dt': result.dt, 'window_samples': result.window,
        'max_condition': result.max_condition,
        'condition_number': _finite(result.condition),
        'drive': {name: {'parameter': parameter, 'unit': unit,
                         'estimate': _floats(result.drive[name]),
                         'std_error': _floats(result.drive_std_error[name]),
                         'written': values[parameter]}
                  for name, parameter, unit in DRIVE},
        'written_as_zero': [{'joint': joint, 'parameter': name} for joint, name in clipped],
        'per_joint': [{'joint': joint, 'condition_number': _finite(fit.condition),
                       'residual_rms': _finite(fit.residual_rms),
                       'residual_relative': _finite(fit.residual_relative),
                       'samples': fit.samples}
                      for joint, fit in zip(result.joints, result.joint_fits)],
        'inertial': None,
    }
    if result.inertial is not None:
        inertial = result.inertial
        document['inertial'] = {
            'condition_number': _finite(result.stacked.condition),
            'residual_relative': _finite(result.stacked.residual_relative),
            'rows': result.stacked.samples,
            'parameters': [{'name': name, 'urdf': float(u), 'estimate': _finite(e),
                            'std_error': _finite(s)}
                           for name, u, e, s in zip(inertial['names'], inertial['urdf'],
                                                    inertial['estimate'],
                                                    inertial['std_error'])],
            'unidentifiable': list(inertial['unidentifiable'])}
    return document
