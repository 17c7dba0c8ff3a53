"""Learned controllers for the satellite: Stable-Baselines3 training
(:mod:`agents.train`), the SB3 ``VecEnv`` adapter (:mod:`agents.vec_env`),
agent-side wrappers (:mod:`agents.wrappers`) and the trained-model
``Policy`` for the evaluation harness (:mod:`agents.policy`).

Importing this package imports nothing heavy; the submodules need the
``agents`` extra (``pip install "sat-attitude-env[agents]"``).
"""
