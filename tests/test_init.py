"""``import reliefkit``: light at import (the ``relief`` entry and --help rely on it), every name on first use."""

from __future__ import annotations

import subprocess
import sys

import pytest

import reliefkit


def test_import_reliefkit_loads_no_dependency_until_a_name_is_used():
    code = (
        "import sys\n"
        "import reliefkit\n"
        "heavy = ('numpy', 'scipy', 'trimesh', 'numba', 'open3d')\n"
        "assert not [m for m in heavy if m in sys.modules], [m for m in heavy if m in sys.modules]\n"
        "from reliefkit import *\n"
        "assert load_mesh.__module__ == 'reliefkit.mesh._io' and Texture.__name__ == 'Texture'\n"
        "assert reliefkit.mesh.unwrap and reliefkit.bake.BakeSettings and reliefkit.InputError\n"
        "assert set(reliefkit.__all__) <= set(dir(reliefkit))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        reliefkit.nothing  # noqa: B018
