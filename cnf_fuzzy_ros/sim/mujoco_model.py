"""
The MuJoCo model of an arm, built from its URDF through MjSpec, for the MuJoCo plant.

Building the model.  MuJoCo builds the arm from the same URDF as the controller's
model (``model.urdf`` or ``robot_description``; for ``model.source: paper``
config/robots/paper_arm.urdf, whose M, C, G are Section 3.1's with G1 = g1 cos q1)
through ``mujoco.MjSpec.from_string``: its ``<inertial>``s, joint axes and
``<dynamics damping friction>`` are MuJoCo's.  Meshes are not needed: every
``<visual>`` is dropped, and so is any ``<collision>`` mesh with a ``package://`` path
(one info line says so; the inertials are kept).  The joints left out of ``joints``
are fixed at 0 (as model/urdf_model.py locks them).  A motor (gear 1, ctrlrange
+-``control.torque_limit``) sits on every kept joint; the URDF's effort limit does not
clamp a second time.  The drive is MuJoCo's own: ``plant.armature`` (joint armature,
added to the diagonal of M), ``plant.damping`` and ``plant.friction_loss`` (added to
the URDF's damping and friction), the URDF's position limits with
``plant.joint_limits`` and contacts between ``<collision>`` geometries with
``plant.self_collision``.  The integrator is ``plant.mujoco_integrator`` (mjINT_RK4
by default) with ``opt.timestep`` = period / ``simulation.plant_substeps``.

Each function is one step of sim.mujoco_plant.MujocoPlant's construction: the URDF's
MjSpec (:func:`urdf_spec`), the kept joints (:func:`keep_joints`), the drive, damping,
limits and motors (:func:`add_drive`), and the integrator that follows mj_forward
(:func:`integrator_of`); and the check that paper_arm.urdf holds the configured paper arm
(:func:`paper_arm_problems`).  MuJoCo (PyPI ``mujoco-core``, the ``mujoco`` extra) is
imported only by :func:`import_mujoco`.
"""

import math
import os
import sys
import xml.etree.ElementTree as ElementTree

from cnf_fuzzy_ros.params.parameter_spec import ConfigError
import numpy as np

#: The command that installs MuJoCo for this package.
INSTALL = "pip install -e '.[mujoco]'"
#: plant.mujoco_integrator -> the mjtIntegrator member.
INTEGRATORS = {'rk4': 'mjINT_RK4', 'euler': 'mjINT_EULER', 'implicitfast': 'mjINT_IMPLICITFAST'}
#: The paper arm's URDF, below the repository root or the package's share directory.
PAPER_ARM_URDF = ('config', 'robots', 'paper_arm.urdf')
#: Section 3.1's parameters that paper_arm.urdf holds.
PAPER_ARM_PARAMETERS = ('model.inertia_a1', 'model.inertia_a2', 'model.inertia_a3',
                        'model.gravity_g1', 'model.gravity_g2')
#: Relative agreement required between paper_arm.urdf and the configured a1..g2.
PAPER_ARM_TOLERANCE = 1e-9


def import_mujoco():
    """Return the mujoco module; without it a ConfigError that names the extra."""
    try:
        import mujoco
    except ImportError:
        raise ConfigError([f"parameter 'plant.engine' is mujoco but the mujoco package is not "
                           f'installed (rule: {INSTALL}, PyPI mujoco-core)']) from None
    return mujoco


def one_line(error):
    """Return MuJoCo's message on one line."""
    return '; '.join(part.strip() for part in str(error).splitlines() if part.strip())


def urdf_spec(mujoco, path, text, source, log):
    """Return the MjSpec of the URDF: visuals and package:// meshes dropped (one info line)."""
    if (path is None) == (text is None):
        raise ConfigError(["parameters 'model.urdf' / 'robot_description': give exactly one "
                           'URDF for the MuJoCo plant'])
    if path is not None:
        try:
            with open(path, encoding='utf-8') as stream:
                text = stream.read()
        except (OSError, UnicodeDecodeError) as error:
            raise ConfigError([f'{source}: cannot be read ({error})']) from None
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise ConfigError([f'{source}: not well-formed XML ({error})']) from None
    dropped = []
    for link in root.iter('link'):
        for element in list(link):
            if element.tag not in ('visual', 'collision'):
                continue
            mesh = element.find('geometry/mesh')
            filename = mesh.get('filename', '') if mesh is not None else ''
            if filename.startswith('package://'):
                dropped.append(filename)
            if element.tag == 'visual' or filename.startswith('package://'):
                link.remove(element)
            elif mesh is not None and path is not None and not os.path.isabs(filename):
                mesh.set('filename', os.path.join(os.path.dirname(os.path.abspath(path)),
                                                  filename))
    if dropped:
        (log or _stderr)(f'MuJoCo plant: {source}: dropped {len(dropped)} package:// '
                         f'mesh(es) ({", ".join(sorted(set(dropped))[:3])}'
                         f'{", ..." if len(set(dropped)) > 3 else ""}); MuJoCo needs no '
                         'meshes, the inertials are kept')
    try:
        return mujoco.MjSpec.from_string(ElementTree.tostring(root, encoding='unicode'))
    except ValueError as error:
        raise ConfigError([f'{source}: MuJoCo cannot compile it ({one_line(error)})']) \
            from None


def _stderr(line):
    print(line, file=sys.stderr)


def keep_joints(spec, joints, source):
    """Return the kept joints in ``joints`` order; the others are deleted (fixed at 0)."""
    mujoco_joints = list(spec.joints)
    if joints is None:
        return mujoco_joints
    names = [joint.name for joint in mujoco_joints]
    by_name = dict(zip(names, mujoco_joints))
    if all(name in by_name for name in joints):
        kept = [by_name[name] for name in joints]
    elif len(joints) == len(names):
        kept = mujoco_joints      # the paper arm's joints may be named otherwise
    else:
        missing = [name for name in joints if name not in by_name]
        raise ConfigError([f"parameter 'joints': {', '.join(map(repr, missing))} not a joint "
                           f'MuJoCo found in {source} (rule: names among {names})'])
    for joint in mujoco_joints:
        if all(joint is not k for k in kept):
            spec.delete(joint)
    return kept


def add_drive(mujoco, spec, kept, drive, torque_limit, joint_limits, viscous, scales=None):
    """
    Set each kept joint's drive, F's viscous damping and limits; put a clamped motor on it.

    ``scales`` (model error: armature, damping, friction loss, n values each, or None)
    multiply the joint's URDF value plus the drive's; F's viscous b_i is added after.
    """
    on, off = mujoco.mjtLimited.mjLIMITED_TRUE, mujoco.mjtLimited.mjLIMITED_FALSE
    ones = (1.0,) * len(kept)
    s_a, s_d, s_f = scales if scales is not None else (ones, ones, ones)
    for i, joint in enumerate(kept):
        if scales is None:       # (unscaled: the sums as they always were)
            joint.armature += drive['armature'][i]
            joint.damping[0] += drive['damping'][i] + viscous[i]
            joint.frictionloss += drive['friction_loss'][i]
        else:
            joint.armature = (joint.armature + drive['armature'][i]) * s_a[i]
            joint.damping[0] = (joint.damping[0] + drive['damping'][i]) * s_d[i] + viscous[i]
            joint.frictionloss = (joint.frictionloss + drive['friction_loss'][i]) * s_f[i]
        has_range = joint.range[0] < joint.range[1]
        joint.limited = on if joint_limits and has_range else off
        joint.actfrclimited = off
        motor = spec.add_actuator()
        motor.name = f'{joint.name}_motor'
        motor.target = joint.name
        motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
        motor.gainprm[0] = 1.0
        motor.ctrllimited = on
        motor.ctrlrange = [-torque_limit[i], torque_limit[i]]


def integrator_of(mujoco, name):
    """Return (integrate, arguments): integrate(m, d, *arguments) follows mj_forward in mj_step."""
    if name == 'rk4':
        return mujoco.mj_RungeKutta, (4,)
    return (mujoco.mj_Euler if name == 'euler' else mujoco.mj_implicit), ()


def paper_arm_problems(m, armature, inertia_scale, mass_scale, cfg):
    """
    Compare paper_arm.urdf's a1..a3, g1, g2 with cfg's; returns the problems.

    ``m`` is the compiled MjModel, ``armature`` the drive's per joint, ``inertia_scale``
    and ``mass_scale`` the model error's s_I and s_m.

    Read from MuJoCo's M and G (qfrc_bias at rest) at q = (0, pi/2) and (0, 0), with
    the armature taken off M's diagonal and the model error's s_I (M) and s_m (G)
    divided out: M11(0, pi/2) = a1, M22 = a2, M12(0, 0) - M22 = a3, G2(0, 0) = g2,
    G1(0, 0) - G2(0, 0) = g1 (G1 with cos q1, as the URDF has it).
    """
    mujoco = import_mujoco()
    d = mujoco.MjData(m)
    inertia = np.zeros((m.nv, m.nv))
    armature = np.diag(armature)
    s_i, s_m = inertia_scale, mass_scale
    held = {}
    for q2 in (0.5 * math.pi, 0.0):
        d.qpos[:] = (0.0, q2)
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, inertia)
        rigid = (inertia - armature) / s_i
        if q2:
            held['model.inertia_a1'] = rigid[0, 0]      # a1 + 2 a3 cos(pi / 2)
            held['model.inertia_a2'] = rigid[1, 1]
        else:
            held['model.inertia_a3'] = rigid[0, 1] - rigid[1, 1]
            held['model.gravity_g2'] = d.qfrc_bias[1] / s_m
            held['model.gravity_g1'] = (d.qfrc_bias[0] - d.qfrc_bias[1]) / s_m
    problems = []
    for name in PAPER_ARM_PARAMETERS:
        value, urdf = float(cfg[name]), float(held[name])
        if abs(value - urdf) > PAPER_ARM_TOLERANCE * max(1.0, abs(urdf)):
            problems.append(f"parameter '{name}' = {value:g}: plant.engine mujoco builds the "
                            f'paper arm from {"/".join(PAPER_ARM_URDF)}, which holds '
                            f'{urdf:.6g} (rule: the paper value; another arm: model.source '
                            'urdf with its URDF)')
    return problems
