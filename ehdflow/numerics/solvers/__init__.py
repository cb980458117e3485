"""The solver toolkit: one home for each solver concept, on plain arrays and sparse matrices.

``system``: the protocol a solvable system implements (residual and Jacobian,
mass matrix, residual and unknown scales); ``sparse``: the registry of direct
solvers, the equilibrated LU, the reused factorisation and flexible GMRES;
``newton``: globalised Newton methods; ``bdf``: BDF2, adaptive BDF2 and time
averages; ``eigen``: shift-invert eigenvalue searches; ``continuation``:
tangent predictors and parameter ramps. Errors are plain (``ValueError``,
``ConvergenceError``); the model layer above names the case key.
"""
