"""The electric–flow coupling of one pair cell: every coupling mode of ``[flow] coupling``.

``pair``: the monolithic two-way (inertial) solve of the pump point's states;
``one_way``: the one-way solve and the Picard iteration (``one_way_coupling``,
``picard_coupling``); ``forces``: the Coulomb force on the MAC faces, shared by all.
For the two-way solve, ``system``: the monolithic residual and Jacobian; ``newton``: the steady
solver; ``linear``: sparse direct solvers; ``stability``: leading
eigenvalues; ``transient``: BDF2 and time averages; ``energy``: the
electric-power balance.
"""
