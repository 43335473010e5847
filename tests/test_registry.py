"""Task families (bimanual_gym.envs.registry): every registered env belongs to one family, and a
new family registers itself and is found by the env registry, the scripted demonstrations and
the LeRobot export without editing them."""

from __future__ import annotations

import gymnasium as gym
import pytest

import bimanual_gym  # noqa: F401  (registers the families)
from bimanual_gym.demos import lerobot_export as lx
from bimanual_gym.demos import scripted
from bimanual_gym.envs import registry
from bimanual_gym.envs.registry import EnvEntry, Strategy, TaskFamily


@pytest.fixture
def clean_registry(monkeypatch):
    monkeypatch.setattr(registry, "_FAMILIES", dict(registry._FAMILIES))
    before = set(gym.registry)
    yield
    for env_id in set(gym.registry) - before:
        del gym.registry[env_id]


def _family(name: str = "test003", env: str = "TestBoardWipe") -> TaskFamily:
    return TaskFamily(
        name=name,
        paper="003",
        robot_type="test_baxter",
        envs=(EnvEntry(env, "bimanual_gym.envs:make_whiteboard_wipe", f"{env}: wipe it"),),
        strategies=(Strategy(f"{name}-plain", name),),
        operator="bimanual_gym.envs.families.whiteboard:scripted_operator",
    )


def test_every_registered_env_has_one_family_and_its_metadata():
    ids = [i for i in gym.registry if i.startswith(f"{registry.NAMESPACE}/")]
    assert len(ids) == sum(len(f.envs) for f in registry.families()) >= 9
    for env_id in ids:
        family = registry.family_of(env_id)
        name = registry.env_name(env_id)
        assert lx.TASK_DESCRIPTIONS[name].startswith(f"{name}: ")
        assert lx.ROBOT_TYPES[name] == family.robot_type
        assert scripted.default_strategy(env_id) == family.strategies[0].name
    assert {f.paper for f in registry.families()} >= {"000", "001", "002", "003", "004"}
    assert scripted.default_strategy("bimanual_gym/BoxTilt-v0") == "dual-arm"
    assert scripted.default_strategy("bimanual_gym/WhiteboardClean-v0") == "assisted"
    with pytest.raises(KeyError, match="envs: "):
        registry.family_of("bimanual_gym/NoSuchTask-v0")


def test_a_new_family_registers_itself_and_is_found_everywhere(clean_registry):
    registry.register_family(_family())
    env_id = "bimanual_gym/TestBoardWipe-v0"
    assert env_id in gym.registry
    assert registry.family_of(env_id).name == "test003"
    assert lx.TASK_DESCRIPTIONS["TestBoardWipe"] == "TestBoardWipe: wipe it"
    assert lx.ROBOT_TYPES["TestBoardWipe"] == "test_baxter"
    assert scripted.default_strategy(env_id) == "test003-plain"
    assert "test003-plain" in scripted.STRATEGIES
    env = scripted.make_env(env_id, None, "test003-plain")
    operator = scripted.scripted_operator(env, "test003-plain", seed=0)
    result = scripted.run_episode(env, operator, seed=0, extra_steps=0)
    assert result.steps > 0 and "wiped_surface_pct" in result.metrics
    with pytest.raises(ValueError, match="does not apply"):
        scripted.make_env(env_id, None, "dual-arm")
    env.close()


def test_registration_rejects_clashes_and_bad_declarations(clean_registry):
    registry.register_family(_family())
    registry.register_family(_family())  # the same declaration again: a no-op
    with pytest.raises(ValueError, match="already registered"):
        registry.register_family(_family(name="other", env="TestBoardWipe"))
    with pytest.raises(ValueError, match="already registered"):
        registry.register_family(_family(env="Elsewhere"))
    with pytest.raises(ValueError, match="another family"):
        TaskFamily("a", "000", "r", _family().envs, (Strategy("s", "b"),), "m:f")
    with pytest.raises(ValueError, match="module:function"):
        EnvEntry("X", "no_colon", "x")
    with pytest.raises(ValueError, match="module:attribute"):
        registry.resolve("nothing")
