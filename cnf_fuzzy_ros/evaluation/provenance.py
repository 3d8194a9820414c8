"""
What made a record: the commit of the checkout and the machine it ran on.

Every committed record under docs/ names its command, its commit and its machine
(platform, processor, CPUs, Python, date, load average); this is where the last two are
read, for the benchmarks, the studies and apps.regenerate_docs alike.
"""

from datetime import datetime, timezone
import os
import platform
import subprocess

__all__ = ['git_commit', 'load_average', 'processor', 'machine_block']


def git_commit(directory=None):
    """Return the commit of the package's checkout (``+dirty`` if modified), or None."""
    directory = directory or os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=directory, capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return None
        status = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                                cwd=directory, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    dirty = '+dirty' if status.returncode == 0 and status.stdout.strip() else ''
    return head.stdout.strip() + dirty


def load_average():
    """Return the 1, 5 and 15 min load averages, rounded."""
    return [round(v, 2) for v in os.getloadavg()]


def processor():
    """Return the CPU model name from /proc/cpuinfo, else what the platform module says."""
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as stream:
            for line in stream:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_block():
    """Return where and on what code the benchmark runs (load average at start only)."""
    return {'platform': platform.platform(), 'processor': processor(),
            'python': platform.python_version(),
            'cpus': os.cpu_count(), 'load_average_start': load_average(),
            'date': datetime.now(timezone.utc).isoformat(timespec='seconds'),
            'git_commit': git_commit()}
