"""A read-only install with no writable HOME still caches its kernels (sphcli/jit_cache.py):
numba's own locators fail there ("cannot cache function ...: no locator available")."""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from sphcli import jit_cache

ROOT = Path(__file__).resolve().parents[2]


def test_the_users_choice_and_a_writable_package_are_left_alone(tmp_path):
    assert jit_cache.cache_dir({"NUMBA_CACHE_DIR": "/x"}, tmp_path) is None
    assert jit_cache.cache_dir({}, tmp_path) is None  # __pycache__ can be made


def test_a_read_only_package_caches_in_the_users_cache_or_the_temp_folder(tmp_path,
                                                                          monkeypatch):
    package = tmp_path / "pkg"
    package.mkdir()
    real = jit_cache._writable
    monkeypatch.setattr(jit_cache, "_writable",
                        lambda folder: False if package in Path(folder).parents else real(folder))
    home = tmp_path / "home"
    assert jit_cache.cache_dir({"HOME": str(home)}, package) == str(home / ".cache" / "sphcli"
                                                                    / "numba")
    monkeypatch.setattr(jit_cache, "_writable",
                        lambda folder: False if (package in Path(folder).parents
                                                 or home in Path(folder).parents)
                        else real(folder))
    got = jit_cache.cache_dir({"HOME": str(home)}, package)
    assert got == str(Path(tempfile.gettempdir()) / f"sphcli-numba-{os.getuid()}")


def test_the_package_sets_it_before_numba_is_imported(tmp_path):
    code = ("import os, sys; import sphcli; import numba; "
            "print(os.environ.get('NUMBA_CACHE_DIR', ''), 'numba' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, cwd=tmp_path, check=True).stdout.split()
    # a writable checkout: numba's own choice (nothing set)
    assert out[-1] == "True" and len(out) == 1
