"""The electric–flow coupling of one pair cell: every coupling mode of ``[flow] coupling``.

``pair``: the monolithic two-way (inertial) solve of the pump point's states
(``CoupledPair``: continuation, stability, time averages); ``one_way``: the
one-way solve and the Picard iteration (``one_way_coupling``,
``picard_coupling``); ``system``: the monolithic residual and Jacobian (a
system of the solver protocol, ``numerics.solvers.system``); ``switch_on`` and
``step_response``: the cell switched on from rest, and its step response;
``forces``: the Coulomb force on the MAC faces, shared by all; ``energy``: the
electric-power balance. Newton, BDF2, eigenvalues and continuation are those
of ``ehdflow.numerics.solvers``.
"""
