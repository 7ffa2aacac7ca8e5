"""Run ``cvr`` inside Blender: ``blender -b scene.blend --python cvr_batch.py -- render -o out_####.exr``.

This file sits in the extension's folder (and in the repository root); it
imports the package it sits in, whatever that folder is called, and hands the
arguments after ``--`` to ``cvr`` (see ``cvr_addon/batch.py``).
"""

import importlib
import sys
from pathlib import Path

_here = Path(__file__).resolve().parent
if str(_here.parent) not in sys.path:
    sys.path.insert(0, str(_here.parent))
importlib.import_module(f"{_here.name}.cvr_addon.batch").main()
