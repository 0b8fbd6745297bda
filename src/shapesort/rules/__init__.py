"""The rules of the sorting game as data and arithmetic: numpy only, never torch or pygame.

``spec`` holds the seed paper's game and the family's ids, ``task`` one variant's rules, ``discounting``
the exact discounted optimum, ``inputs`` the checks on what a user hands the env, and ``baselines``
the oracle and random policies.
"""
