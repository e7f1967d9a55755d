"""Evaluation of the freeway controllers: scenarios x controllers x seeds, the paper's tables.

``harness`` runs the grid in worker processes with a result cache, ``report`` turns the
records into the paper's tables (mean, 95 % CI, % change vs no control), ``plots`` draws
the figures, ``cli`` is the ``evaluate`` command.
"""
