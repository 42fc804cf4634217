"""The published stance program (reachbot_manipulation's single-stance site assignment), kept
apart from the planner: no other module of the package imports it.

:mod:`reachbot.stance_program.program` builds the MILP for HiGHS and the branch and bound that
solves it; :mod:`reachbot.stance_program._bb` holds the branch and bound's compiled kernels.
``benchmarks/bench_planner.py`` times both against the published figures.
"""
