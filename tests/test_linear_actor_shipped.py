"""The shipped linear actor (agents/pretrained/linear_actor_crn): loaded by
name through agents.load_policy, checked against the package's manifest,
listed and flown like every shipped agent; agents.ship ships such a run."""

import json
import shutil

import numpy as np
import pytest

import agents.policy as agent_policy
from agents.checksums import verify_checksums, write_checksums
from agents.errors import AgentLoadError
from agents.linear_actor import LinearActor, load_actor
from agents.policy import PRETRAINED_DIR, load_policy, pretrained_names
from sat_attitude_env import ENV_ID
from sat_attitude_env.scenarios import make_env

NAME = "linear_actor_crn"
SHIPPED = PRETRAINED_DIR / NAME


def test_listed_and_loaded_by_name():
    assert NAME in pretrained_names()
    policy = load_policy(NAME)
    assert isinstance(policy, LinearActor)
    assert policy.name == NAME and policy.env_id == ENV_ID
    provenance = json.loads((SHIPPED / "run.json").read_text())
    assert provenance["hyperparams_file"] == "agents/hyperparams/linear_actor_crn_day_fixed_removal.yml"
    assert provenance["producer"] == "agents.crn_search" and "shipped_from" in provenance


def test_actions_equal_load_actor_bit_for_bit():
    by_name, direct = load_policy(NAME), load_actor(SHIPPED, verify=False)
    env = make_env("paper", 2, orbits=1.0)
    obs, _ = env.reset(seed=[0, 1])
    for p in (by_name, direct):
        p.reset(seed=0, num_envs=2)
    actions = []
    for _ in range(200):
        a = by_name.act(obs)
        np.testing.assert_array_equal(a, direct.act(obs))
        actions.append(a)
        obs, *_ = env.step(a)
    env.close()
    assert np.abs(np.array(actions)[:, :, :3]).max() > 0  # not vacuous: the wheels act


def _copy_pretrained(tmp_path, monkeypatch):
    pretrained = tmp_path / "pretrained"
    shutil.copytree(PRETRAINED_DIR, pretrained)
    monkeypatch.setattr(agent_policy, "PRETRAINED_DIR", pretrained)
    return pretrained


def test_corrupt_shipped_actor_is_refused(tmp_path, monkeypatch):
    pretrained = _copy_pretrained(tmp_path, monkeypatch)
    assert load_policy(NAME).name == NAME  # the copy verifies
    npz = pretrained / NAME / "actor.npz"
    raw = bytearray(npz.read_bytes())
    raw[len(raw) // 2] ^= 1
    npz.write_bytes(bytes(raw))
    with pytest.raises(AgentLoadError, match=f"{NAME}/actor.npz does not match its SHA-256"):
        load_policy(NAME)
    # Its directory given as a path is checked against the package's manifest too.
    with pytest.raises(AgentLoadError, match=f"{NAME}/actor.npz does not match its SHA-256"):
        load_policy(pretrained / NAME)
    # An actor file the manifest does not list is refused.
    shutil.copy2(SHIPPED / "actor.npz", npz)
    sums = pretrained / "SHA256SUMS"
    sums.write_text("".join(line + "\n" for line in sums.read_text().splitlines()
                            if not line.endswith(f"{NAME}/actor.json")))
    with pytest.raises(AgentLoadError, match=f"{NAME}/actor.json is not listed"):
        load_policy(NAME)


def test_ship_a_search_run(tmp_path, monkeypatch):
    from agents.ship import ship

    run = tmp_path / "seed_0"
    (run / "final").mkdir(parents=True)
    for f in ("actor.json", "actor.npz"):
        shutil.copy2(SHIPPED / f, run / "final" / f)
    write_checksums(run / "final")
    (run / "run.json").write_text(json.dumps({
        "producer": "agents.crn_search", "config": {"seed": 0},
        "command": "python -m agents.crn_search train --hyperparams linear_actor_crn_day_fixed_removal --seed 0 "
                   "--out /x/runs/lin/seed_0"}))
    pretrained = _copy_pretrained(tmp_path, monkeypatch)
    target = ship(run, "lin_again", pretrained=pretrained)
    assert sorted(p.name for p in target.iterdir()) == ["actor.json", "actor.npz", "run.json"]
    sums = verify_checksums(pretrained)
    assert {"lin_again/actor.npz", "lin_again/run.json", f"{NAME}/actor.npz", "sac/policy.json"} <= set(sums)
    manifest = json.loads((target / "run.json").read_text())
    assert manifest["hyperparams_file"] == "agents/hyperparams/linear_actor_crn_day_fixed_removal.yml"
    assert manifest["command"].endswith("--out seed_0") and manifest["shipped_from"]["run_dir"] == "seed_0"
    again = load_policy("lin_again")
    assert isinstance(again, LinearActor) and again.name == "lin_again"
    for k, v in load_actor(SHIPPED, verify=False).params[0].arrays().items():
        np.testing.assert_array_equal(again.params[0].arrays()[k], v)


def test_the_benchmark_lists_and_resolves_it():
    pytest.importorskip("stable_baselines3")
    from sat_attitude_bench.policies import load_agents, resolve_policy, row_metadata

    (agent,) = load_agents([NAME])  # the default, every shipped agent, includes it (above)
    assert isinstance(agent, LinearActor) and agent.name == NAME
    assert row_metadata(agent) == {"stage": None, "sees_yaw": False}
    assert resolve_policy(NAME, "paper").env_id == ENV_ID
