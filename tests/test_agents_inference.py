"""Agent files and inference: the compiled actor (agents.inference) against
Stable-Baselines3's predict() within a stated tolerance, bit for bit
against itself; the pickle-free files (agents.artifacts) and what a
directory of pickles may do; agents.ship's checks."""

import base64
import io
import json
import pickle
import shutil
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")
pytest.importorskip("safetensors")

from agents.artifacts import PickleTrustWarning, has_safe_agent, read_safe_agent  # noqa: E402
from agents.checksums import write_checksums  # noqa: E402
from agents.errors import AgentLoadError, RunDirError  # noqa: E402
from agents.inference import UnsupportedActor, extract_actor  # noqa: E402
from agents.policy import PRETRAINED_DIR, load_policy, pretrained_names  # noqa: E402

#: Every shipped agent: a new one is checked as soon as it is shipped.
SHIPPED = pretrained_names()
#: The shipped linear actors (agents.linear_actor: no torch model, no compiled
#: MLP actor; tests/test_linear_actor_shipped.py checks them); every other
#: shipped agent is a Stable-Baselines3 agent and must pass every test here.
LINEAR = [n for n in SHIPPED if (PRETRAINED_DIR / n / "actor.json").is_file()]
SB3 = [n for n in SHIPPED if n not in LINEAR]

#: |compiled - predict()| allowed, in agent action units (actions in [-1, 1]).
#: predict() runs float32 torch (and is fed the normalised observation
#: rounded to float32); the compiled actor runs float64.  The largest
#: difference measured is 3.8e-6 (sac; benchmarks/agent_inference.py's
#: "max diff"); torch's own differences between CPUs are ~1e-8, so 1e-5
#: holds on any x86-64 CPU.
TOLERANCE = 1e-5


def _predict_path(policy, name="predict"):
    """The same agent acting through predict() instead of the compiled actor."""
    slow = type(policy)(policy.model, policy.spec, policy.env_id, policy.env_obs_dim, obs_mean=policy._mean,
                        obs_var=None if policy._std is None else policy._std**2, clip_obs=policy._clip,
                        epsilon=0.0, name=name, observation_names=policy.observation_names, direct_actor=False,
                        control_period=policy.control_period)
    assert slow._actor is None
    return slow


def test_shipped_agents_are_pickle_free():
    assert SB3
    for name in SHIPPED:
        files = sorted(p.name for p in (PRETRAINED_DIR / name).iterdir())
        assert not {"model.zip", "vecnormalize.pkl"} & set(files), (name, files)
        if name in LINEAR:
            assert files == ["actor.json", "actor.npz", "run.json"], (name, files)
        else:
            assert has_safe_agent(PRETRAINED_DIR / name)
    listed = (PRETRAINED_DIR / "SHA256SUMS").read_text()
    assert ".pkl" not in listed and ".zip" not in listed


@pytest.mark.parametrize("name", SB3)
def test_compiled_actor_equals_predict_within_tolerance(name):
    model = load_policy(name).model
    actor = extract_actor(model)
    rng = np.random.default_rng(1)
    dim = model.observation_space.shape[0]
    cols = actor.columns or dim
    n = 7
    if actor.recurrent:
        state = None
        for step in range(12):
            obs = (3.0 * rng.standard_normal((n, dim))).astype(np.float32)
            starts = rng.random(n) < 0.2 if step else np.ones(n, dtype=bool)
            want, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
            got = actor.act(obs, starts)
            np.testing.assert_allclose(got, want, rtol=0, atol=TOLERANCE)
            np.testing.assert_allclose(actor.state[0], state[0], rtol=0, atol=TOLERANCE)
            np.testing.assert_allclose(actor.state[1], state[1], rtol=0, atol=TOLERANCE)
    else:
        obs = (3.0 * rng.standard_normal((64, dim))).astype(np.float32)
        want, _ = model.predict(obs, deterministic=True)
        got = actor.act(obs[:, :cols])
        assert got.dtype == np.float64 and got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=TOLERANCE)
        # Not vacuous: the actions vary.
        assert np.ptp(got, axis=0).max() > 0.1


@pytest.mark.parametrize("name", SB3)
def test_agent_policy_both_paths_agree_within_tolerance(name):
    """A stretch of act() calls: the compiled actor's actions (raw
    observations, normalised inside) against the predict path's."""
    fast = load_policy(name)
    assert fast._actor is not None
    slow = _predict_path(fast)
    rng = np.random.default_rng(2)
    for p in (fast, slow):
        p.reset(seed=0, num_envs=3)
    scale = fast.spec.action_scale
    for _ in range(45):
        obs = (1e-3 * rng.standard_normal((3, fast.env_obs_dim))).astype(np.float32)
        used = scale > 0  # a zero scale switches the coils off
        np.testing.assert_allclose(fast.act(obs)[:, used] / scale[used], slow.act(obs)[:, used] / scale[used],
                                   rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("name", [n for n in ("ppo_lqg_memory", "recurrent_ppo", "sac", "ppo_maneuver_bc")
                                  if n in SHIPPED])
def test_compiled_path_is_exact_alone_or_in_a_batch_and_across_loads(name):
    """One code path: a row acted alone equals the same row in a batch,
    and a second load acts identically, bit for bit."""
    a, b = load_policy(name), load_policy(name)
    rng = np.random.default_rng(3)
    alone = [load_policy(name) for _ in range(2)]
    for p in (a, b):
        p.reset(num_envs=4)
    for p in alone:
        p.reset(num_envs=1)
    for _ in range(25):
        obs = (1e-3 * rng.standard_normal((4, a.env_obs_dim))).astype(np.float32)
        batch = a.act(obs)
        np.testing.assert_array_equal(batch, b.act(obs))
        for i, p in enumerate(alone):
            np.testing.assert_array_equal(p.act(obs[i:i + 1]), batch[i:i + 1])


def test_compiled_actor_reads_the_weights_at_reset():
    import torch

    policy = load_policy("ppo")
    obs = np.zeros((2, policy.env_obs_dim), dtype=np.float32)
    policy.reset(num_envs=2)
    assert np.abs(policy.act(obs)).max() > 0
    with torch.no_grad():
        policy.model.policy.action_net.weight.zero_()
        policy.model.policy.action_net.bias.zero_()
    policy.reset(num_envs=2)
    np.testing.assert_array_equal(policy.act(obs), 0.0)


def test_holding_call_returns_a_copy_and_checks_the_shape():
    policy = load_policy("ppo") if "ppo" in SHIPPED else pytest.skip("ppo not shipped")
    obs = np.zeros((2, policy.env_obs_dim), dtype=np.float32)
    policy.reset(num_envs=2)
    a = policy.act(obs)
    b = policy.act(obs)
    b[:] = 5.0
    np.testing.assert_array_equal(policy.act(obs), a)
    with pytest.raises(ValueError, match="observation must have shape"):
        policy.act(np.zeros((2, policy.env_obs_dim + 1)))


def _tiny_model(normalize=True):
    from stable_baselines3 import PPO

    from agents.vec_env import make_training_env

    env = make_training_env(n_envs=1, agent=dict(history=1, decision_period=10),
                            normalize=dict(norm_obs=True, norm_reward=False) if normalize else None)
    return PPO("MlpPolicy", env, n_steps=8, batch_size=8, seed=0, policy_kwargs=dict(net_arch=[8])), env


def test_unsupported_actor_falls_back_to_predict():
    from stable_baselines3 import PPO

    from agents.vec_env import make_training_env

    env = make_training_env(n_envs=1, agent=dict(history=1, decision_period=10))
    model = PPO("MlpPolicy", env, use_sde=True, n_steps=8, batch_size=8, seed=0)
    with pytest.raises(UnsupportedActor, match="gSDE"):
        extract_actor(model)


# --- files ---------------------------------------------------------------

ENV_ID = "sat_attitude_env/EarthPointing-v0"


def _agent_dir(tmp_path, name="agent"):
    """An agent directory written by training's save_agent_files, with a run.json."""
    from agents.rundir import save_agent_files

    model, env = _tiny_model()
    directory = tmp_path / name
    names = save_agent_files(model, env, directory)
    assert {"model.zip", "vecnormalize.pkl", "policy.safetensors", "policy.json", "normalize.json"} <= set(names)
    (directory / "run.json").write_text(json.dumps({"algo": "ppo", "env": ENV_ID, "agent": {"decision_period": 10},
                                                    "normalize": {"norm_obs": True}}))
    return directory, model


def test_training_saves_load_without_pickles_to_the_same_weights(tmp_path):
    import torch

    directory, model = _agent_dir(tmp_path)
    loaded, norm = read_safe_agent(directory, "ppo")
    want = model.policy.state_dict()
    got = loaded.policy.state_dict()
    assert want.keys() == got.keys()
    assert all(torch.equal(want[k], got[k]) for k in want)
    vn = model.get_env()
    assert norm["obs_mean"] == [float(x) for x in vn.obs_rms.mean]
    policy = load_policy(directory)  # no opt-in needed: the pickles beside it are never opened
    obs = np.zeros((1, policy.env_obs_dim), dtype=np.float32)
    np.testing.assert_allclose(policy.act(obs), _predict_path(policy).act(obs), rtol=0, atol=TOLERANCE)


class _Payload:
    """Unpickling this touches ``marker``: the code a pickle can run."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def _pickled_only(tmp_path, marker):
    """A directory with only SB3 pickles, vecnormalize.pkl a payload, re-hashed."""
    directory, _ = _agent_dir(tmp_path, "old")
    for f in ("policy.safetensors", "policy.json", "normalize.json"):
        (directory / f).unlink()
    (directory / "vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    write_checksums(directory, ["model.zip", "vecnormalize.pkl"])
    return directory


def test_a_rehashed_pickle_payload_runs_nothing_without_the_opt_in(tmp_path):
    marker = tmp_path / "payload_ran"
    directory = _pickled_only(tmp_path, marker)
    with pytest.raises(AgentLoadError, match=r"only pickled agent files .*trust_pickles=True"):
        load_policy(directory)
    assert not marker.exists()
    from sat_attitude_bench.policies import load_agents, resolve_policy

    with pytest.raises(AgentLoadError, match="trust_pickles"):
        load_agents([str(directory)])
    with pytest.raises(AgentLoadError, match="trust_pickles"):
        resolve_policy(str(directory), None)
    assert not marker.exists()
    # The opt-in unpickles (the payload is real: the test can fail) and says what that means.
    with pytest.warns(PickleTrustWarning, match=r"runs whatever code .*not who wrote them"):
        with pytest.raises(AgentLoadError, match="not a VecNormalize file"):
            load_policy(directory, trust_pickles=True)
    assert marker.exists()


def test_pickles_beside_the_safe_files_are_never_opened(tmp_path):
    marker = tmp_path / "payload_ran"
    directory, _ = _agent_dir(tmp_path)
    # A model.zip whose data entry unpickles a payload, re-hashed with everything else.
    buf = io.BytesIO()
    with zipfile.ZipFile(directory / "model.zip") as old, zipfile.ZipFile(buf, "w") as new:
        for item in old.namelist():
            content = old.read(item)
            if item == "data":
                data = json.loads(content)
                data["policy_class"][":serialized:"] = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
                content = json.dumps(data).encode()
            new.writestr(item, content)
    (directory / "model.zip").write_bytes(buf.getvalue())
    (directory / "vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    write_checksums(directory)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PickleTrustWarning)
        load_policy(directory)
        load_policy(directory, trust_pickles=True)
    assert not marker.exists()
    # The payload is real: Stable-Baselines3's own loader runs it.
    from stable_baselines3 import PPO

    try:
        PPO.load(directory / "model.zip")
    except Exception:  # noqa: BLE001  the payload is not a policy class
        pass
    assert marker.exists()


def test_resume_needs_the_opt_in(tmp_path):
    from agents.rundir import load_checkpoint

    (tmp_path / "checkpoints" / "step_000000000064").mkdir(parents=True)
    with pytest.raises(RunDirError, match="--trust-pickles"):
        load_checkpoint(tmp_path, None, None)


def test_bad_safe_files_are_refused_naming_the_file(tmp_path):
    directory, _ = _agent_dir(tmp_path)
    spec = json.loads((directory / "policy.json").read_text())
    spec["policy_class"] = "os.system"
    (directory / "policy.json").write_text(json.dumps(spec))
    write_checksums(directory)
    with pytest.raises(AgentLoadError, match=r"policy.json: policy class 'os.system' is not one this loader builds"):
        load_policy(directory)
    spec["policy_class"] = "stable_baselines3.common.policies.ActorCriticPolicy"
    spec["policy_kwargs"]["activation_fn"] = {"class": "builtins.eval"}
    (directory / "policy.json").write_text(json.dumps(spec))
    write_checksums(directory)
    with pytest.raises(AgentLoadError, match="class 'builtins.eval' is not one"):
        load_policy(directory)
    spec["policy_kwargs"]["activation_fn"] = {"class": "torch.nn.modules.activation.Tanh"}
    (directory / "policy.json").write_text(json.dumps(spec))
    write_checksums(directory)
    load_policy(directory)
    (directory / "policy.safetensors").write_bytes(b"\x08" + b"\x00" * 7 + b"{}")
    with pytest.raises(AgentLoadError, match="does not match its SHA-256"):
        load_policy(directory)
    with pytest.raises(AgentLoadError, match="policy.safetensors does not hold this policy's weights"):
        load_policy(directory, verify=False)


def test_agents_path_that_does_not_exist_is_named():
    from sat_attitude_bench.policies import check_agent_names, resolve_policy

    with pytest.raises(ValueError, match=r"\['/nonexistent'\] do not exist"):
        check_agent_names(["/nonexistent"])
    with pytest.raises(ValueError, match="'/nonexistent': the path does not exist"):
        resolve_policy("/nonexistent")
    with pytest.raises(ValueError, match="unknown shipped agent"):
        check_agent_names(["no_such_agent"])


# --- agents.ship ---------------------------------------------------------


def _run_of(tmp_path, name):
    """A run directory holding a shipped agent's files as its final/."""
    run = tmp_path / "run"
    (run / "final").mkdir(parents=True)
    for f in (PRETRAINED_DIR / name).iterdir():
        shutil.copy2(f, (run if f.name == "run.json" else run / "final") / f.name)
    write_checksums(run / "final")
    return run


def _copy_pretrained(tmp_path):
    target = tmp_path / "pretrained"
    shutil.copytree(PRETRAINED_DIR, target)
    return target


def _snapshot(directory: Path) -> dict:
    return {p.relative_to(directory).as_posix(): p.read_bytes() for p in directory.rglob("*") if p.is_file()}


def test_ship_refuses_to_rehash_a_corrupted_shipped_agent(tmp_path):
    from agents.ship import ship

    run = _run_of(tmp_path, "ppo")
    pretrained = _copy_pretrained(tmp_path)
    weights = pretrained / "sac" / "policy.safetensors"
    data = bytearray(weights.read_bytes())
    data[-1] ^= 1
    weights.write_bytes(bytes(data))
    before = _snapshot(pretrained)
    with pytest.raises(RuntimeError, match=r"sac/policy.safetensors does not match its SHA-256"):
        ship(run, "ppo_again", pretrained=pretrained)
    assert _snapshot(pretrained) == before


def test_ship_into_a_copy_and_the_manifest_stays_verified(tmp_path):
    from agents.ship import ship

    run = _run_of(tmp_path, "ppo")
    pretrained = _copy_pretrained(tmp_path)
    target = ship(run, "ppo_again", pretrained=pretrained)
    from agents.checksums import verify_checksums

    sums = verify_checksums(pretrained)
    assert "ppo_again/policy.safetensors" in sums and "sac/policy.json" in sums
    assert (target / "policy.safetensors").read_bytes() == (PRETRAINED_DIR / "ppo" / "policy.safetensors").read_bytes()
    shipped = json.loads((target / "run.json").read_text())
    # Paths outside the repository by their last component; the recorded command's, relative to its --out's parent.
    assert shipped["shipped_from"] == {"run_dir": "run", "which": "final"}
    assert "--out ppo3 " in shipped["command"]


def test_ship_refuses_a_directory_that_is_not_its_own(tmp_path):
    from agents.ship import main, ship

    run = _run_of(tmp_path, "ppo")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    (foreign / "SHA256SUMS").write_text(f"{'0' * 64}  notes.txt\n")
    before = _snapshot(foreign)
    with pytest.raises(ValueError, match="notes.txt is not a shipped agent"):
        ship(run, "ppo", pretrained=foreign)
    assert _snapshot(foreign) == before
    (foreign / "notes.txt").unlink()
    before = _snapshot(foreign)
    with pytest.raises(ValueError, match="line .*notes.txt.* is not a shipped agent's file"):
        ship(run, "ppo", pretrained=foreign)
    assert _snapshot(foreign) == before
    # Unrelated files without a manifest: refused, nothing hashed.
    other = tmp_path / "other"
    other.mkdir()
    (other / "data.csv").write_text("1,2\n")
    with pytest.raises(SystemExit, match="is not a shipped-agents directory"):
        main([str(run), "ppo", "--pretrained", str(other)])
    assert sorted(p.name for p in other.iterdir()) == ["data.csv"]


def test_ship_with_bad_arguments_leaves_nothing_behind(tmp_path, monkeypatch):
    from agents.ship import main

    monkeypatch.chdir(tmp_path)
    pretrained = _copy_pretrained(tmp_path)
    before = _snapshot(pretrained)
    for argv in (["fake", "SHA256SUMS"], ["fake", "newname"], [str(_run_of(tmp_path, "ppo")), "SHA256SUMS"]):
        with pytest.raises(SystemExit, match="agents.ship: "):
            main(argv + ["--pretrained", str(pretrained)])
    assert _snapshot(pretrained) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pretrained", "run"]
    with pytest.raises(SystemExit, match="fake/final does not exist"):
        main(["fake", "x", "--pretrained", str(pretrained)])


def test_shipped_manifests_hold_no_absolute_path():
    from agents.ship import portable_manifest

    def strings(v):
        if isinstance(v, dict):
            for x in v.values():
                yield from strings(x)
        elif isinstance(v, list):
            for x in v:
                yield from strings(x)
        elif isinstance(v, str):
            yield v

    for name in SHIPPED:
        manifest = json.loads((PRETRAINED_DIR / name / "run.json").read_text())
        bad = [s for s in strings(manifest) if s.startswith("/") or " /" in s]
        assert not bad, (name, bad)
    m = portable_manifest({"command": "sat-attitude train --out /x/runs/a --seeds 0 1", "out": "/x/runs/a/seed_0",
                           "args": {"out": "/x/runs/a/seed_0", "hyperparams": str(PRETRAINED_DIR.parent / "h.yml")},
                           "other": "/elsewhere/file.yml"}, Path("/x/runs/a/seed_0"))
    assert m == {"command": "sat-attitude train --out a --seeds 0 1", "out": "a/seed_0",
                 "args": {"out": "a/seed_0", "hyperparams": "agents/h.yml"}, "other": "file.yml"}
