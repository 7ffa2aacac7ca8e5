"""Long work as jobs: cancellable, stepped by a timer, reporting progress.

``frame_jobs`` renders and recovers frames in this Blender; ``background_job``
does the same with the pixels rendered by a second Blender (``background_blender``
starts and watches it, ``background_child`` is the script it runs);
``recovery_thread`` runs a recovery off Blender's main thread.
"""
