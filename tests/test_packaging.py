"""``pip install .`` installs kernels/ as warpdamp.kernels and no top-level ``kernels`` package."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_regular_install_maps_kernels(tmp_path):
    target = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                        "--target", str(target), str(ROOT)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (target / "warpdamp" / "kernels" / "contact.py").is_file()
    assert not (target / "kernels").exists()
    env = dict(os.environ, PYTHONPATH=str(target))
    r = subprocess.run([sys.executable, "-c", "import warpdamp.kernels.contact as c, warpdamp; print(c.__file__)"],
                       capture_output=True, text=True, cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    assert str(target) in r.stdout


def test_editable_install_maps_kernels():
    import warpdamp.kernels.contact as c

    assert Path(c.__file__).resolve() == ROOT / "kernels" / "contact.py"
