"""Plugins (solvers/plugins.py): entry points and package.module:Class, their providers in the key, and one line
for a plugin that fails while the built-ins go on working."""
from __future__ import annotations

from importlib.metadata import EntryPoint

import pytest

from solvers import plugins
from solvers.ensemble import make_specs
from solvers.integrators import BUILTIN_METHODS, METHODS, integrate, method_from_plugin
from solvers.validation import InputError

GROUP = "suspension_drops.methods"


def _registry(monkeypatch, *eps):
    monkeypatch.setattr(plugins, "entry_points", lambda group: [EntryPoint(n, v, group) for n, v in eps])
    return plugins.Registry(GROUP, BUILTIN_METHODS, method_from_plugin, "method")


def test_an_entry_point_method_is_registered_and_named_in_the_list(monkeypatch):
    reg = _registry(monkeypatch, ("good", "plugin_fixtures.fake_plugins:GoodMethod"))
    assert list(reg) == [*BUILTIN_METHODS, "good"]
    m = reg["good"]
    assert m.norm == "rms" and m.adaptive and m.summary == "RK23 under another name."
    assert m.provider.name == "plugin_fixtures.fake_plugins" and m.provider.version.startswith("sha256-")


def test_a_failing_plugin_is_one_line_naming_it_and_the_builtins_still_work(monkeypatch):
    reg = _registry(monkeypatch, ("broken", "plugin_fixtures.broken_import:X"),
                    ("notsolver", "plugin_fixtures.fake_plugins:NotASolver"),
                    ("badcontrol", "plugin_fixtures.fake_plugins:BadControl"),
                    ("ode113", "plugin_fixtures.fake_plugins:GoodMethod"))
    assert list(reg) == list(BUILTIN_METHODS)
    assert reg["ode113"] is BUILTIN_METHODS["ode113"]  # a plugin cannot take a built-in's name
    for name, words in (("broken", "dependency is missing"), ("notsolver", "neither an OdeSolver subclass"),
                        ("badcontrol", "control must be one of"), ("ode113", "the name is a built-in's")):
        msg = reg.broken[name]
        assert "\n" not in msg and words in msg and (name == "ode113" or f"'{name}'" in msg)
    with pytest.raises(plugins.PluginError, match="dependency is missing"):
        reg.lookup("broken")


def test_a_path_spelling_runs_and_its_provider_is_in_the_drops_key(tmp_path):
    name = "plugin_fixtures.fake_plugins:GoodMethod"
    res = integrate(lambda t, y: -y, [1.0], (0.0, 1.0), name)
    assert res.status == 0 and abs(res.y_final[0] - 0.36787944) < 1e-3
    spec = make_specs(10, [2.0], 1, name, t_max=10.0)[0]
    assert spec.settings()["method_provider"] == str(METHODS[name].provider)
    assert ":" not in spec.key and "." not in spec.key  # a file name carries it; "_" stays the fields' separator
    assert spec.key.startswith("N10_h2_seed0_plugin-fixtures-fake-plugins-GoodMethod_")


def test_a_new_version_of_a_plugin_is_another_key(monkeypatch):
    name = "plugin_fixtures.fake_plugins:GoodMethod"
    before = make_specs(10, [2.0], 1, name, t_max=10.0)[0].key
    m = METHODS[name]
    monkeypatch.setitem(METHODS._loaded(), name, type(m)(**{**m.__dict__, "provider": plugins.Provider("x", "2")}))
    assert make_specs(10, [2.0], 1, name, t_max=10.0)[0].key != before


def test_a_path_that_does_not_import_is_refused_in_one_line():
    with pytest.raises(InputError, match=r"^nosuch\.mod:X: cannot import nosuch\.mod \(ModuleNotFoundError"):
        METHODS.lookup("nosuch.mod:X")
    with pytest.raises(InputError, match="has no attribute 'Missing'"):
        METHODS.lookup("plugin_fixtures.fake_plugins:Missing")
