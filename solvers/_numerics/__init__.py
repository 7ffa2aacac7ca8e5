"""Internal numerical helpers of the recovery methods; not part of the public API.

``linops`` (sampling, gradients, B-spline filters and their adjoints), ``filters``
(small neighbourhood filters), ``cg`` (conjugate gradients on channel stacks),
``pdhg`` and ``tv_steps`` (the primal-dual solver and TV's blocked step),
``data_constraint`` (the data-fidelity ball), ``fill`` and ``irls_tv`` (cheap
fills used as starting points), ``parallel`` (row slabs in threads).
"""
