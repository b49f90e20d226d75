"""The scene type: validation with clear messages, derived quantities, TOML round trip."""

import math

import pytest

from lattice.scene import PRESETS, Scene, SceneError


def test_canonical_scene():
    s = PRESETS["canonical"]
    assert (s.Rp, s.R, s.k, s.J, s.eps) == (60, 38, 1, 0.0013, 0.15)
    assert s.h == pytest.approx(0.102, abs=5e-4)
    assert s.d == pytest.approx(5.7)
    assert s.control == "displacement"


def test_thickness_and_J_are_one_parameter():
    s = Scene.from_h(0.1549)
    assert s.J == pytest.approx(0.003, rel=1e-3)
    assert Scene(J=0.003).h == pytest.approx(0.1549, rel=1e-3)
    assert Scene().replace(h=0.2).h == pytest.approx(0.2, rel=1e-14)


@pytest.mark.parametrize("kw, words", [
    (dict(R=60.0), "rim radius"),                    # rim larger than the sheet
    (dict(R=52.0), "rim radius"),                    # beyond the hexagon's inradius
    (dict(J=-0.001), "J must be positive"),
    (dict(k=0.0), "k must be positive"),
    (dict(eps=0.5), "eps must lie"),
    (dict(eps=-0.1), "eps must lie"),
    (dict(eps=float("nan")), "finite"),
    (dict(Cp=float("inf")), "finite"),
    (dict(xi=0.0), "xi must be positive"),
    (dict(eps=0.1, F=0.01), "exactly one load"),
    (dict(eps=None, F=-1.0), "F is a downward force"),
    (dict(Rp="60"), "must be a number"),
])
def test_bad_scenes_are_rejected_with_the_numbers(kw, words):
    with pytest.raises(SceneError, match=words):
        Scene(**kw)


def test_bad_thickness():
    with pytest.raises(SceneError, match="thickness"):
        Scene.from_h(-0.1)
    with pytest.raises(SceneError, match="thickness"):
        Scene().replace(h=float("nan"))


def test_toml_round_trip(tmp_path):
    s = Scene(Rp=40, R=25.5, J=0.002, eps=0.2, Cp=2e-5, xi=0.4, buckle_azimuth=math.pi / 3)
    p = tmp_path / "s.toml"
    s.save(p)
    assert Scene.load(p) == s
    f = Scene(eps=None, F=0.003)
    f.save(p)
    assert Scene.load(p) == f
    p.write_text("Rp = 30.0\nR = 20.0\nh = 0.1\n")
    assert Scene.load(p).h == pytest.approx(0.1)
    p.write_text("Rp = 30.0\nwidth = 3\n")
    with pytest.raises(SceneError, match="unknown scene fields"):
        Scene.load(p)
    p.write_text("Rp = [\n")
    with pytest.raises(SceneError, match="not valid TOML"):
        Scene.load(p)
    with pytest.raises(SceneError, match="does not exist"):
        Scene.load(tmp_path / "missing.toml")


def test_scenes_are_immutable():
    s = Scene()
    with pytest.raises(Exception):
        s.R = 30.0
    t = s.replace(R=30.0)
    assert s.R == 38.0 and t.R == 30.0
