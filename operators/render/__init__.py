"""Scene plus mask in, sparse passes out: the render back-ends and what they share.

``sparse`` is the entry (:func:`~.sparse.render_sparse`, :func:`~.sparse.refine`,
:func:`~.sparse.choose_backend`); ``camera_backend``, ``grid_backend`` and
``mask_backend`` are the three ways to render the chosen pixels; ``camera_view``
describes the scene camera, ``scene_state`` the temporary scene copy every render
runs on, ``render_passes`` one Cycles render read back pass by pass, and
``calibration`` the once-per-build check of the sparse camera. ``guides`` renders
the albedo guide and ``adaptive`` a second pass where the first recovery is least
certain.
"""
