"""The benchmark and the command line, the top layer of the project.

Layers import one way only::

    sat_attitude_env   environment, Policy protocol, scenarios, evaluator
        ^
    baselines          classical controllers and their registry
        ^
    agents             learned agents, their algorithm registry, the parallel grid
                       (local processes or Ray) and the RLlib entry point
        ^
    sat_attitude_bench benchmark table and figure, paper reproduction, progress bars,
                       the ``sat-attitude`` command

:mod:`sat_attitude_bench.benchmark` scores every registered controller and
shipped agent on the benchmark scenarios; :mod:`sat_attitude_bench.reproduce`
runs the paper's stages; :mod:`sat_attitude_bench.report` builds the tables;
:mod:`sat_attitude_bench.cli` is the console entry point.
"""
