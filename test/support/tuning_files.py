"""The files of a tiny tuner study: a short base config and a small search space."""

#: alpha per joint and gamma: a space every tuner test can sample quickly
SPACE = ('parameters:\n'
         '  control.alpha: {low: 2.0, high: 20.0, log: true, per_joint: true}\n'
         '  fuzzy.gamma: {low: 10.0, high: 5000.0, log: true}\n')
#: the metrics' error window starts at 0.3 s, inside the tests' 0.6 s runs
BASE = '/**:\n  ros__parameters:\n    metrics:\n      error_window_start: 0.3\n'


def write_study_files(directory, space=SPACE):
    """Write base.yaml and space.yaml into ``directory``; return (directory, base, space)."""
    base = directory / 'base.yaml'
    base.write_text(BASE, encoding='utf-8')
    space_path = directory / 'space.yaml'
    space_path.write_text(space, encoding='utf-8')
    return directory, str(base), str(space_path)
