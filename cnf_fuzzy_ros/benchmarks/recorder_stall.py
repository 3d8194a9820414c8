"""
The recorder stopped under load: which transport of its process loses nothing (issue 21).

    python -m cnf_fuzzy_ros.benchmarks.recorder_stall --out docs/benchmarks/recorder_stall.json

Each run starts ``bag_recorder`` with one of :data:`VARIANTS` for its process, two spin
loops that hold both cores, and the load publisher (ros/load_publisher.py: the six
default topics at ``rate`` Hz, reliable, keep last 10000).  Once the recorder has
recorded some of every topic it is stopped with SIGSTOP for ``stall`` s while the
publisher pushes, then continued; after the publisher's messages are acknowledged (or
not) the recorder is stopped with SIGINT and its bag is counted against what was
published (bags.completeness).  Recorded per run: the counts, the missing messages per
topic, the Fast DDS shared-memory segments the recorder had mapped before the stop, and
the ports it listens on that another file replaced by the end, while it still runs (a
port found "not ok" is removed and created again by the next process that opens it).

Variants (the nodes' own processes keep the LOCALHOST range in every one):

* ``shm_default``: the recorder as the nodes run, LOCALHOST: shared memory and UDP set
  by rmw_fastrtps, health-check timeout 1 s (Fast DDS's default);
* ``udp``: bags.writer.recorder_environment('udp'), UDPv4 on the loopback only;
* ``shm_health_30s``: recorder_environment('shm_health'): shared memory with a 30 s
  health-check timeout on the recorder's ports, and UDPv4 on the loopback;
* ``shm_health_100ms``: the same profile with 100 ms, a control: the same transports as
  ``shm_health_30s`` with a timeout the stall exceeds many times.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

from cnf_fuzzy_ros.bags.completeness import bag_counts, incomplete_lines, topic_tally
from cnf_fuzzy_ros.bags.writer import DEFAULT_TOPICS, PROFILES_VARIABLE, recorder_command
from cnf_fuzzy_ros.bags.writer import recorder_environment
from cnf_fuzzy_ros.benchmarks.bench import emit_record, out_problem
from cnf_fuzzy_ros.evaluation.provenance import machine_block
from cnf_fuzzy_ros.orchestration.node_processes import signal_group
from cnf_fuzzy_ros.ros.environment import child_environment, ros_environment
import yaml

SPIN = [sys.executable, '-c', 'while True: pass']
VARIANTS = ('shm_default', 'udp', 'shm_health_30s', 'shm_health_100ms')
#: the health-check timeout of the shipped shared-memory profile, as written in it
SHIPPED_HEALTH_CHECK = '<healthy_check_timeout_ms>30000</healthy_check_timeout_ms>'


def variant_environment(variant, scratch):
    """Return the variables of the recorder's process for ``variant`` (over the run's)."""
    if variant == 'shm_default':
        return {}
    if variant == 'udp':
        return recorder_environment('udp')
    env = recorder_environment('shm_health')
    if variant == 'shm_health_30s':
        return env
    with open(env[PROFILES_VARIABLE], encoding='utf-8') as stream:
        text = stream.read()
    assert SHIPPED_HEALTH_CHECK in text, 'the shipped profile changed'
    path = os.path.join(scratch, 'fastdds_recorder_shm_100ms.xml')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text.replace(SHIPPED_HEALTH_CHECK,
                                  '<healthy_check_timeout_ms>100</healthy_check_timeout_ms>'))
    return {**env, PROFILES_VARIABLE: path}


def shared_memory_maps(pid):
    """
    Return {path: inode} of the Fast DDS /dev/shm files process ``pid`` maps.

    Only files still in /dev/shm as mapped: a participant that ended (this process's
    status reader) removes its files, which the recorder may still map.
    """
    out = {}
    try:
        with open(f'/proc/{pid}/maps', encoding='ascii', errors='replace') as stream:
            for line in stream:
                fields = line.split()
                if len(fields) >= 6 and fields[5].startswith('/dev/shm/fastrtps_'):
                    try:
                        if os.stat(fields[5]).st_ino == int(fields[4]):
                            out[fields[5]] = int(fields[4])
                    except OSError:
                        pass
    except OSError:
        pass
    return out


def own_ports(pid):
    """
    Return {port file: inode} of the shared-memory ports process ``pid`` listens on.

    A listening process holds the port's lock file (``<port>_el``, exclusive, or
    ``_sl``, shared) open; the ports it only writes to have none of its locks.
    """
    out = {}
    try:
        names = os.listdir(f'/proc/{pid}/fd')
    except OSError:
        return out
    for name in names:
        try:
            target = os.readlink(f'/proc/{pid}/fd/{name}')
        except OSError:
            continue
        if target.startswith('/dev/shm/fastrtps_port') and target[-3:] in ('_el', '_sl'):
            try:
                out[target[:-3]] = os.stat(target[:-3]).st_ino
            except OSError:
                out[target[:-3]] = None
    return out


def replaced_ports(before):
    """
    Return the ports of ``before`` (:func:`own_ports`) now another file or gone.

    A port found "not ok" is removed and created again by the next process that opens
    it (SharedMemGlobal::open_port in Fast DDS): a new inode under the same name.
    """
    out = []
    for path, inode in before.items():
        try:
            now = os.stat(path).st_ino
        except OSError:
            now = None
        if now != inode:
            out.append(os.path.basename(path))
    return sorted(out)


def wait_recording(bag, timeout):
    """
    Wait until the recorder's flushed bag holds a message of every default topic.

    Read from the bag's metadata.yaml, which each flush rewrites to describe exactly the
    flushed data (bags.writer.BagWriter.flush).  Returns whether it did within ``timeout``.
    """
    path = os.path.join(bag, 'metadata.yaml')
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with open(path, encoding='utf-8') as stream:
                info = yaml.safe_load(stream)['rosbag2_bagfile_information']
            counts = {t['topic_metadata']['name']: t['message_count']
                      for t in info['topics_with_message_count']}
            if all(counts.get(topic, 0) > 0 for topic in DEFAULT_TOPICS):
                return True
        except (OSError, KeyError, TypeError, yaml.YAMLError):
            pass
        time.sleep(0.05)
    return False


def stop_process(proc, sig=signal.SIGINT, timeout=30):
    """Signal ``proc``'s group; SIGKILL it after ``timeout`` s; return its exit code."""
    signal_group(proc.pid, sig)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        signal_group(proc.pid, signal.SIGKILL)
        return proc.wait()


def stalled_run(variant, stall, scratch, env, rate=1000.0, after=3.0, payload=0, busy=2):
    """
    One run: the recorder of ``variant`` stopped ``stall`` s under load; return the record.

    The publisher publishes for ``stall + after`` s; ``payload`` doubles are added to each
    /controller_internals message (0: the nodes' 25).
    """
    run_dir = tempfile.mkdtemp(prefix=f'{variant}_', dir=scratch)
    bag = os.path.join(run_dir, 'bag')
    recorder_env = child_environment({**env, **variant_environment(variant, run_dir)})
    spinners = [subprocess.Popen(SPIN, start_new_session=True) for _ in range(busy)]
    log = open(os.path.join(run_dir, 'recorder.log'), 'wb')
    recorder = subprocess.Popen(recorder_command(bag), env=recorder_env, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
    duration = stall + after
    load = subprocess.Popen([sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.bag_bench',
                             'publish', '--duration', str(duration), '--rate', str(rate),
                             '--payload', str(payload)],
                            env=child_environment(env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    record = {'variant': variant, 'stall_s': stall, 'rate_hz': rate, 'publish_s': duration,
              'payload_doubles': payload, 'busy_loops': busy}
    try:
        if not wait_recording(bag, 60.0):
            record['error'] = 'the recorder recorded nothing within 60 s'
            return record
        before = shared_memory_maps(recorder.pid)
        listening = own_ports(recorder.pid)
        os.kill(recorder.pid, signal.SIGSTOP)
        stopped = time.monotonic()
        time.sleep(stall)
        os.kill(recorder.pid, signal.SIGCONT)
        record['stall_measured_s'] = round(time.monotonic() - stopped, 3)
        out, err = load.communicate(timeout=duration + 120)
        time.sleep(1.0)
        replaced = replaced_ports(listening)
    finally:
        os.kill(recorder.pid, signal.SIGCONT)
        for proc in spinners:
            stop_process(proc, signal.SIGKILL)
        if load.poll() is None:
            stop_process(load, signal.SIGKILL)
        record['recorder_exit_code'] = stop_process(recorder)
        log.close()
    if load.returncode != 0:
        record['error'] = err[-2000:]
        return record
    report = json.loads(out.strip().splitlines()[-1])
    stamps = {}
    counts = bag_counts(report['published'], topic_tally(bag, stamps))
    missing = incomplete_lines(counts, stamps=stamps)
    record.update({
        'all_acked': report['all_acked'],
        'published': report['published'],
        'recorded': {topic: c['recorded'] for topic, c in counts.items()},
        'missing': missing,
        'complete': not missing,
        'shm_segments_mapped': len(before),
        'shm_segments_before': sorted(os.path.basename(p) for p in before),
        'shm_ports_listening': sorted(os.path.basename(p) for p in listening),
        # the recorder's port files replaced by the end: the health check found them
        # "not ok" (a port the stall did not trip keeps its file)
        'shm_ports_replaced': replaced,
    })
    return record


def summarize(runs):
    """Return one row per (variant, stall, payload): complete runs of all, worst fraction."""
    rows = {}
    for run in runs:
        key = (run['variant'], run['stall_s'], run['payload_doubles'])
        row = rows.setdefault(key, {'variant': key[0], 'stall_s': key[1],
                                    'payload_doubles': key[2], 'runs': 0, 'complete': 0,
                                    'errors': 0, 'worst_recorded_fraction': 1.0})
        row['runs'] += 1
        if 'error' in run:
            row['errors'] += 1
            continue
        row['complete'] += bool(run['complete'])
        fraction = min(run['recorded'][t] / run['published'][t] for t in DEFAULT_TOPICS)
        row['worst_recorded_fraction'] = round(min(row['worst_recorded_fraction'],
                                                   fraction), 4)
    return list(rows.values())


def run(variants=VARIANTS, stalls=(1.5, 3.0, 5.0), repeats=3, payloads=(0,), rate=1000.0):
    """Run every (repeat, stall, payload, variant), interleaved; return the JSON record."""
    env = ros_environment(default_domain_id=180 + os.getpid() % 50)
    runs = []
    with tempfile.TemporaryDirectory(prefix='recorder_stall_') as scratch:
        for repeat in range(repeats):
            for payload in payloads:
                for stall in stalls:
                    for variant in variants:
                        record = stalled_run(variant, stall, scratch, env, rate,
                                             payload=payload)
                        record['repeat'] = repeat
                        print(json.dumps({k: record.get(k) for k in (
                            'variant', 'stall_s', 'payload_doubles', 'complete', 'missing',
                            'shm_segments_mapped', 'shm_ports_replaced',
                            'error')}), file=sys.stderr, flush=True)
                        runs.append(record)
    return {'command': 'python -m cnf_fuzzy_ros.benchmarks.recorder_stall ' +
                       ' '.join(sys.argv[1:]),
            'ros_domain_id': int(env['ROS_DOMAIN_ID']), 'cpus': os.cpu_count(),
            'machine': machine_block(),
            'load_average_at_end': [round(v, 2) for v in os.getloadavg()],
            'summary': summarize(runs), 'runs': runs}


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m cnf_fuzzy_ros.benchmarks.recorder_stall',
                                     description=__doc__.strip().splitlines()[0])
    parser.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument('--stalls', nargs='+', type=float, default=[1.5, 3.0, 5.0])
    parser.add_argument('--payloads', nargs='+', type=int, default=[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--out', help='also write the JSON record here')
    args = parser.parse_args(argv)
    problem = out_problem(args.out) if args.out else None
    if problem:                         # before the runs: minutes are not lost to a bad path
        print(f'recorder_stall: {problem}', file=sys.stderr)
        return 2
    record = run(args.variants, args.stalls, args.repeats, args.payloads, args.rate)
    return emit_record(record, args.out, 'recorder_stall')


if __name__ == '__main__':
    sys.exit(main())
