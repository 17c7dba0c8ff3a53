"""The agents' CLI without the agents extra: help works, train names the extra.

Run in a fresh interpreter: in this one, other test modules have already
imported torch and Stable-Baselines3, which would hide an import of them.
"""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

_WITHOUT_EXTRA = """
import sys


class NotInstalled:
    # Imports of the agents extra fail as if it were not installed (a None
    # in sys.modules instead would look installed to scipy's torch probe).
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in ("torch", "stable_baselines3", "sb3_contrib"):
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)


sys.meta_path.insert(0, NotInstalled())
from sat_attitude_bench.cli import main
{body}
"""


def _run(body: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _WITHOUT_EXTRA.format(body=body)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_help_works_without_the_agents_extra():
    result = _run("main(['--help'])")
    assert result.returncode == 0, result.stderr
    assert "train" in result.stdout


@pytest.mark.parametrize("argv", [["train", "--out", "unused"], ["train", "--help"]])
def test_train_names_the_extra_or_helps(argv):
    result = _run(f"raise SystemExit(main({argv!r}))")
    if "--help" in argv:
        assert result.returncode == 0 and "--hyperparams" in result.stdout and "recurrent_ppo" in result.stdout
    else:
        assert result.returncode != 0 and 'pip install "sat-attitude-env[agents]"' in result.stderr
        assert "Traceback" not in result.stderr


@pytest.mark.parametrize("flag, value", [("--timesteps", "-5"), ("--n-envs", "0"), ("--checkpoint-freq", "0"),
                                         ("--eval-orbits", "nan"), ("--seed", "-1"), ("--keep-checkpoints", "0")])
def test_train_refuses_bad_counts_before_training(flag, value, capsys, tmp_path):
    from sat_attitude_bench.cli import main

    with pytest.raises(SystemExit) as e:
        main(["train", "--out", str(tmp_path / "run"), flag, value])
    assert e.value.code == 2
    assert f"argument {flag}" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
