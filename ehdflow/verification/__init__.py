"""Verification problems: test cases with known answers, off the production path.

``plates``: parallel-plate problems (``plate_problem``, ``PlateGeometry``);
``exact``: the exact hydrostatic solutions of unipolar injection between
plates (``PlateInjection``, ``current_factor``); ``electroconvection``: the
linear threshold of electroconvection between plates with unipolar injection.

Imported by tests, docs/scripts, examples and benchmarks only, never by the
solver packages or the jobs. The package sits above ``ehdflow.coupled``: it
may import ``coupled``, ``electric``, ``flow``, ``domain``, ``numerics``,
``config`` and ``io``, and nothing above (``pump``, ``jobs``, ``cli``, ``api``).
"""
