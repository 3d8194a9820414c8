"""The environment of each process the bringup starts: the run's, plus its spec's own."""

import os
import sys
import xml.etree.ElementTree as ElementTree

from cnf_fuzzy_ros.bags.writer import PROFILES_VARIABLE, recorder_environment
from cnf_fuzzy_ros.orchestration.node_processes import NodeProcesses, ProcessSpec, RECORDER
from cnf_fuzzy_ros.orchestration.run_plan import extra_specs

PRINT_VAR = [sys.executable, '-c',
             'import os; print(os.environ.get("RUN_VAR"), os.environ.get("OWN_VAR"))']
NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def profile(path):
    """Return (transport types, interface allowlists, initial peers, builtin) of a profile."""
    root = ElementTree.parse(path).getroot()
    types = [t.text for t in root.iterfind('.//f:transport_descriptor/f:type', NS)]
    allow = [a.text for a in root.iterfind('.//f:interfaceWhiteList/f:address', NS)]
    peers = [a.text for a in root.iterfind('.//f:initialPeersList//f:address', NS)]
    builtin = root.find('.//f:useBuiltinTransports', NS).text
    return types, allow, peers, builtin


def test_the_recorder_spec_runs_on_udp_on_the_loopback_only(tmp_path):
    (spec,) = extra_specs('cnf', tmp_path / 'bag')
    assert spec.name == RECORDER
    assert spec.env == recorder_environment('udp')
    assert spec.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    path = spec.env[PROFILES_VARIABLE]
    assert os.path.basename(path) == 'fastdds_recorder_udp.xml'
    # no shared memory, nothing but 127.0.0.1: discovery too stays on this machine
    assert profile(path) == (['UDPv4'], ['127.0.0.1'], ['127.0.0.1'], 'false')
    assert extra_specs('cnf', None) == []


def test_the_measured_alternative_keeps_shared_memory_with_a_long_health_check():
    path = recorder_environment('shm_health')[PROFILES_VARIABLE]
    assert profile(path) == (['SHM', 'UDPv4'], ['127.0.0.1'], ['127.0.0.1'], 'false')
    root = ElementTree.parse(path).getroot()
    (timeout,) = root.iterfind('.//f:healthy_check_timeout_ms', NS)
    assert int(timeout.text) == 30000


def test_a_specs_env_reaches_its_process_only(tmp_path):
    specs = [ProcessSpec('plain', PRINT_VAR),
             ProcessSpec('own', PRINT_VAR, {'OWN_VAR': 'mine', 'RUN_VAR': 'overridden'})]
    processes = NodeProcesses(specs, {'RUN_VAR': 'run'}, str(tmp_path))
    processes.start()
    for proc in processes.procs:
        assert proc.wait(timeout=30) == 0
    logs = {p.spec.name: open(p.log_path).read().split() for p in processes.procs}
    assert logs == {'plain': ['run', 'None'], 'own': ['overridden', 'mine']}
