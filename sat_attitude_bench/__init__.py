"""The benchmark and the command line, the top layer of the project.

Layers import one way only::

    sat_attitude_env   environment, Policy protocol, scenarios, evaluator, parallel grid
        ^
    baselines          classical controllers and their registry
        ^
    agents             learned agents and their algorithm registry
        ^
    sat_attitude_bench benchmark table, paper reproduction, the ``sat-attitude`` command

:mod:`sat_attitude_bench.benchmark` scores every registered controller and
shipped agent on the benchmark scenarios; :mod:`sat_attitude_bench.reproduce`
runs the paper's stages; :mod:`sat_attitude_bench.report` builds the tables;
:mod:`sat_attitude_bench.cli` is the console entry point.
"""
