"""The agents' CLI without the agents extra: help works, train names the extra."""

import sys

import pytest


def test_help_and_missing_extra(monkeypatch, capsys):
    for name in ("torch", "stable_baselines3", "sb3_contrib"):
        monkeypatch.setitem(sys.modules, name, None)
    from sat_attitude_bench.cli import main

    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0 and "train" in capsys.readouterr().out
    with pytest.raises(SystemExit, match=r'pip install "sat-attitude-env\[agents\]"'):
        main(["train", "--out", "unused"])
