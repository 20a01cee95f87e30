"""Generic nonlinear solvers: Newton with line search and cut-back (:mod:`.newton`),
bordered systems for a Lagrange-multiplier constraint and arc-length continuation
(:mod:`.continuation`); sparse linear and eigen backends live in :mod:`.linear` and
:mod:`.eigen`.  All take callables and a ``solve(K, r)`` hook, so dense (numpy) and sparse
(scipy.sparse) problems use the same code.
"""
