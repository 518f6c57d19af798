"""Tests for the procedural / solid texture databank (reliefkit.textures._procedural)."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.textures import (
    procedural,
    procedural_dims,
    procedural_image,
    procedural_names,
    register_texture,
    texel_centers,
)

NAMES = procedural_names()
# textures that jump by design: checker changes colour at its cell faces
DISCONTINUOUS = {"checker"}
EXPECTED = {
    "perlin",
    "fbm",
    "marble",
    "wood",
    "bricks",
    "cobblestones",
    "worley",
    "checker",
    "sine",
    "bumps",
    "constant",
}


def _points(dim: int, n: int = 4000, seed: int = 7) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.5, 1.5, size=(n, dim))


def test_procedural_names_contains_databank():
    assert EXPECTED <= set(NAMES)
    assert NAMES == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dim", [2, 3])
def test_procedural_deterministic_in_range(name, dim):
    assert dim in procedural_dims(name)
    p = _points(dim)
    a = procedural(name, p, seed=3) if "seed" in _params(name) else procedural(name, p)
    b = procedural(name, p.copy(), seed=3) if "seed" in _params(name) else procedural(name, p.copy())
    assert a.dtype == np.float32 and a.shape == (len(p),)
    np.testing.assert_array_equal(a, b)
    assert np.all((a >= 0) & (a <= 1))
    if name == "constant":
        assert np.all(a == 0.5)
    else:
        # a pattern, not a flat colour: a real spread of values over 3 units of space
        assert a.std() > 0.05, f"{name} is nearly constant (std {a.std():.3g})"


def _params(name: str) -> tuple[str, ...]:
    from reliefkit.textures._procedural import _REGISTRY

    return _REGISTRY[name].params


@pytest.mark.parametrize("name", [n for n in NAMES if "seed" in _params(n)])
def test_procedural_seed_changes_pattern(name):
    p = _points(3, n=2000)
    a = procedural(name, p, seed=1)
    b = procedural(name, p, seed=2)
    assert np.abs(a - b).max() > 0.05


@pytest.mark.parametrize("name", sorted(set(NAMES) - DISCONTINUOUS))
def test_procedural_solid_continuous(name):
    """A step of 1e-5 units changes the value by at most a Lipschitz-like bound.

    At frequency <= 8 every pattern's slope is below ~1e3 per unit (the steepest are
    the smoothstep edges of bricks' bevel and cobblestones' gap), so a 1e-5 step must
    move the value by less than 1e-2; a jump (a seam, a hash discontinuity) would be
    of order 0.1 - 1.
    """
    p = _points(3, n=5000, seed=11)
    rng = np.random.default_rng(12)
    step = rng.normal(size=p.shape)
    step *= 1e-5 / np.linalg.norm(step, axis=1, keepdims=True)
    a = procedural(name, p).astype(np.float64)
    b = procedural(name, p + step).astype(np.float64)
    assert np.abs(a - b).max() < 1e-2


def test_procedural_checker_hand_computed():
    # frequency 2: squares of side 0.5; cell (i, j) is white (1) when i + j is even
    uv = np.array([[0.1, 0.1], [0.6, 0.1], [0.6, 0.6], [0.1, 0.6], [-0.1, 0.1], [1.1, 1.6]])
    expected = [1, 0, 1, 0, 0, 0]  # (-0.1, 0.1): cell (-1, 0), odd; (1.1, 1.6): cell (2, 3), odd
    np.testing.assert_array_equal(procedural("checker", uv, frequency=2), expected)
    xyz = np.array([[0.1, 0.1, 0.1], [0.1, 0.1, 0.6], [0.6, 0.6, 0.6]])
    np.testing.assert_array_equal(procedural("checker", xyz, frequency=2, low=0.25, high=0.75), [0.75, 0.25, 0.25])


def test_procedural_sine_hand_computed():
    # 0.5 + sin(2 pi f x) / 2 along direction (1, 0): x = 1/8 at f = 2 is a crest
    uv = np.array([[0.125, 0.3], [0.375, 0.9], [0.0, 0.0]])
    np.testing.assert_allclose(procedural("sine", uv, frequency=2, direction=(1, 0)), [1.0, 0.0, 0.5], atol=1e-6)


def test_procedural_perlin_zero_at_lattice():
    # gradient noise vanishes at lattice points, so perlin = 0.5 there (Perlin 2002)
    lattice = np.stack(np.meshgrid(np.arange(-3, 4), np.arange(-3, 4), np.arange(-3, 4)), -1).reshape(-1, 3)
    np.testing.assert_allclose(procedural("perlin", lattice / 4.0, frequency=4.0), 0.5, atol=1e-6)


def test_procedural_frequency_scales_space():
    p = _points(3, n=500)
    np.testing.assert_allclose(
        procedural("fbm", p, frequency=2.0), procedural("fbm", p / 2.0, frequency=4.0), atol=1e-6
    )


def test_procedural_unknown_name_lists_known():
    with pytest.raises(InputError, match="use one of .*checker.*marble"):
        procedural("plaid", np.zeros((3, 2)))


def test_procedural_unknown_option_lists_accepted():
    with pytest.raises(InputError, match="no option colour.*frequency"):
        procedural("checker", np.zeros((3, 2)), colour=1)


@pytest.mark.parametrize(
    "points, params",
    [
        (np.zeros((3, 4)), {}),
        (np.array([[0.0, np.nan]]), {}),
        (np.zeros((3, 2)), {"frequency": -1}),
        (np.zeros((3, 2)), {"frequency": 0}),
    ],
)
def test_procedural_bad_input_raises(points, params):
    with pytest.raises(InputError):
        procedural("checker", points, **params)


def test_procedural_keeps_leading_shape():
    p = texel_centers(4, 5)
    assert procedural("marble", p).shape == (4, 5)


def test_procedural_image_matches_texel_centres():
    tex = procedural_image("checker", (6, 8), frequency=2)
    assert tex.shape == (6, 8, 1) and tex.bit_depth == 32
    expected = procedural("checker", texel_centers(6, 8), frequency=2)
    np.testing.assert_array_equal(tex.data[:, :, 0], expected)
    # row 0 is the top (v near 1), column 0 the left (u near 0): v = 11/12 is in cell j = 1, u = 1/16 in i = 0
    assert tex.data[0, 0, 0] == 0.0 and tex.data[-1, 0, 0] == 1.0


def test_procedural_image_bad_size_raises():
    with pytest.raises(InputError, match="image size"):
        procedural_image("checker", 0)


def test_register_texture_adds_and_validates():
    @register_texture("_test_ramp", dims=(2,))
    def _ramp(p, *, slope=1.0):
        return p[:, 0] * slope

    try:
        np.testing.assert_allclose(procedural("_test_ramp", np.array([[0.25, 0.0], [2.0, 0.0]]), slope=2), [0.5, 1.0])
        with pytest.raises(InputError, match="accepts 2D points"):
            procedural("_test_ramp", np.zeros((2, 3)))
    finally:
        from reliefkit.textures._procedural import _REGISTRY

        _REGISTRY.pop("_test_ramp")


def test_solid_names_before_import_are_the_registrys_built_ins():
    # what `relief displace --help` lists without importing numpy is what the registry holds once imported
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from reliefkit._choices import solid_texture_names\n"
        "before = solid_texture_names()\n"
        "assert 'numpy' not in sys.modules\n"
        "from reliefkit.textures import procedural_dims, procedural_names\n"
        "after = tuple(n for n in procedural_names() if 3 in procedural_dims(n))\n"
        "assert before == after == solid_texture_names(), (before, after)\n"
        "print(','.join(before))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert set(done.stdout.strip().split(",")) == EXPECTED


def test_solid_names_include_a_texture_registered_later(monkeypatch):
    from reliefkit._choices import solid_texture_names
    from reliefkit.textures import _procedural

    monkeypatch.setattr(_procedural, "_REGISTRY", dict(_procedural._REGISTRY))  # the others' registry is kept

    @register_texture("flat_for_solid_names_test", dims=(3,))
    def _flat(p, *, level: float = 0.5):
        return np.full(len(p), level)

    @register_texture("plane_only_for_solid_names_test", dims=(2,))
    def _plane(p, *, level: float = 0.5):
        return np.full(len(p), level)

    names = solid_texture_names()
    assert "flat_for_solid_names_test" in names and "plane_only_for_solid_names_test" not in names
