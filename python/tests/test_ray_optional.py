"""Ray is optional: importing the package does not import it (dlguard.ray imports it when
called)."""

import subprocess
import sys


def test_the_package_imports_without_ray():
    code = "import sys, dlguard; print('ray' in sys.modules, hasattr(dlguard, 'merge'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"], out
