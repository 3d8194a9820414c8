"""The package's own names: what a script uses, each documented, none imported early."""

import importlib
import inspect
import os
import subprocess
import sys

import cnf_fuzzy_ros
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.mark.parametrize('name', cnf_fuzzy_ros.__all__)
def test_every_exported_name_is_its_layers_object(name):
    module, attribute = cnf_fuzzy_ros._EXPORTS[name]
    home = importlib.import_module(f'cnf_fuzzy_ros.{module}')
    assert getattr(cnf_fuzzy_ros, name) is getattr(home, attribute)


@pytest.mark.parametrize('name', [n for n in cnf_fuzzy_ros.__all__
                                  if inspect.isfunction(getattr(cnf_fuzzy_ros, n))])
def test_every_exported_function_has_a_numpydoc_docstring(name):
    doc = inspect.getdoc(getattr(cnf_fuzzy_ros, name))
    for section in ('Parameters\n----------', 'Returns\n-------'):
        assert section in doc, f'{name}: no {section.splitlines()[0]} section'
    documented = doc.split('Parameters\n----------')[1].split('\n\n')[0]
    for parameter in inspect.signature(getattr(cnf_fuzzy_ros, name)).parameters:
        assert f'{parameter} :' in documented, f'{name}: {parameter} is not documented'


def test_importing_the_package_imports_none_of_its_layers():
    code = ('import sys; import cnf_fuzzy_ros; '
            "print(sorted(m for m in sys.modules if m.startswith('cnf_fuzzy_ros.')), "
            "'numpy' in sys.modules)")
    out = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    assert out.split() == ['[]', 'False']


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match='no attribute'):
        cnf_fuzzy_ros.simulation


def test_the_docstring_example_runs(tmp_path):
    cfr = cnf_fuzzy_ros
    cfg = cfr.load_config(os.path.join(ROOT, 'config', 'paper.yaml'), node='sim')
    result = cfr.simulate(cfg, 'cnf_af2', duration=0.2)
    entry = result.summary(cfg)
    entries = cfr.run_batch([cfg, cfr.make_config({'control.alpha': 6.0})], 'cnf_af2',
                            duration=0.2)
    assert entries[0]['metrics']['rms_error'] == pytest.approx(entry['metrics']['rms_error'])
    assert [j['joint'] for j in cfr.design(cfg)['joints']] == list(cfg.joints)
    with pytest.raises(cfr.ConfigError):
        cfr.make_config({'control.alpha': -1})
