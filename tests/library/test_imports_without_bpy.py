"""The layering: the library (cvr.solvers) and the cvr command (cvr_addon/cli.py) import without bpy."""
import subprocess
import sys


def test_solvers_and_cli_import_without_bpy():
    code = ("import sys; sys.modules['bpy'] = None; "
            "import cvr.solvers, cvr.cvr_addon.cli; cvr.cvr_addon.cli.build_parser(); print('ok')")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "ok" in result.stdout
