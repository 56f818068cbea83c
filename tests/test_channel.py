"""Channel shapes: normalisation, derivatives, contact lines, tables."""

import numpy as np
import pytest

from fvsolver.errors import InputError
from fvsolver.model.channel import Cosine, Parabola, Polynomial, Power, Table, read_table

SHAPES = {
    "parabola": Parabola(),
    "parabola_m": Parabola(0.08),
    "polynomial": Polynomial([0.3, 0.5, 4.0, 1.0]),
    "cosine": Cosine(2.0),
    "cosine_m": Cosine(0.3, 0.01),
    "power": Power(3.0),
    "power_m": Power(2.5, 0.02, 0.1),
}


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_derivatives_match_finite_differences(name):
    ch = SHAPES[name]
    y = np.linspace(-0.4, 0.4, 41) * (0.2 if name.endswith("_m") else 1.0) + 1e-3
    h = 1e-5 * (0.2 if name.endswith("_m") else 1.0)
    np.testing.assert_allclose(ch.b_y(y), (ch.b(y + h) - ch.b(y - h)) / (2 * h),
                               rtol=1e-7, atol=1e-7 * np.abs(ch.b_y(y)).max())
    np.testing.assert_allclose(ch.b_yy(y), (ch.b_y(y + h) - ch.b_y(y - h)) / (2 * h),
                               rtol=1e-6, atol=1e-6 * np.abs(ch.b_yy(y)).max())


@pytest.mark.parametrize("name", ["parabola", "cosine", "power"])
def test_dimensionless_shapes_are_normalised(name):
    ch = SHAPES[name]
    assert ch.b(0.0) == 0.0
    np.testing.assert_allclose(ch.b(np.array([-0.5, 0.5])), 1.0, rtol=1e-14)
    assert ch.symmetric


def test_asymmetric_polynomial_bottom_and_contact_lines():
    ch = SHAPES["polynomial"]
    assert not ch.symmetric
    assert abs(ch.b_y(ch.y_bottom)) < 1e-12 and ch.b_yy(ch.y_bottom) > 0
    yl, yr = ch.contact_lines(1.5)
    assert yl < ch.y_bottom < yr
    np.testing.assert_allclose(ch.b(np.array([yl, yr])), 1.5, rtol=1e-14)
    inside = np.linspace(yl, yr, 101)[1:-1]
    assert np.all(ch.b(inside) < 1.5)


def test_polynomial_without_a_well_is_rejected():
    with pytest.raises(InputError, match="no local minimum"):
        Polynomial([0.0, 1.0, -1.0])
    with pytest.raises(InputError, match="no local minimum"):
        Polynomial([0.0, 0.0, 0.0, 1.0])  # y^3: b' has a double root at an inflection


@pytest.mark.parametrize("coefficients, bottom", [
    ([0.0, 0.0, 0.0, 0.0, 16.0], 0.0),  # a flat-bottomed well: b'' = 0 at the bottom
    ([0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 64.0], 0.0),  # b' = 384 y^5, a quintuple root
    ([1.0, 0.0, -2.0, 0.0, 1.0], -1.0),  # two wells of equal depth: the first one
])
def test_any_polynomial_with_a_well_is_accepted(coefficients, bottom):
    ch = Polynomial(coefficients)
    # the bottom of a flat well is ill-defined in y; its height is not
    assert ch.b(ch.y_bottom) == pytest.approx(ch.b(bottom), abs=1e-12)
    assert ch.y_bottom == pytest.approx(bottom, abs=1e-2)
    if coefficients[4] == 16.0:  # the same channel as power n = 4: the same contact lines
        np.testing.assert_allclose(ch.contact_lines(0.7), Power(4.0).contact_lines(0.7),
                                   rtol=1e-9)


def test_cosine_overflow_is_reported():
    with pytest.raises(InputError, match="overflow"):
        SHAPES["cosine"].contact_lines(2.5)  # crests are at b = 2


def test_table_recovers_a_parabola_and_its_derivatives(rng):
    y = np.linspace(-0.6, 0.6, 241)
    exact = Parabola()
    ch = Table(y, exact.b(y), smoothing=1e-12)
    yi = np.linspace(-0.5, 0.5, 51)
    np.testing.assert_allclose(ch.b_y(yi), exact.b_y(yi), atol=1e-5)
    np.testing.assert_allclose(ch.b_yy(yi), exact.b_yy(yi), rtol=1e-3)
    # with noise of 0.5 % of the depth, the smoothed slope stays within a few percent
    noisy = Table(y, exact.b(y) + rng.normal(0, 5e-3, y.size))
    assert np.max(np.abs(noisy.b_y(yi) - exact.b_y(yi))) < 0.1
    assert abs(noisy.y_bottom) < 0.02


def _write(tmp_path, text):
    p = tmp_path / "channel.csv"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, match",
    [
        ("y,z\n" + "".join(f"{i},{i*i}\n" for i in range(-5, 6)), "needs 'y' and 'b'"),
        ("y,b\n" + "".join(f"{i},{i*i}\n" for i in range(-2, 2)), "at least 7"),
        ("y,b\n" + "".join(f"{-i},{i*i}\n" for i in range(-5, 6)), "strictly increasing"),
        ("y,b\n" + "".join(f"{i},{'nan' if i == 0 else i*i}\n" for i in range(-5, 6)), "NaN"),
        ("y,b\n" + "".join(f"{i},x\n" for i in range(-5, 6)), "not two numbers"),
    ],
)
def test_bad_tables(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        read_table(_write(tmp_path, text))


def test_table_whose_minimum_is_at_an_end(tmp_path):
    y = np.linspace(0, 1, 20)
    with pytest.raises(InputError, match="lowest point"):
        Table(y, y**2)


def test_table_smoothing_does_not_depend_on_units(rng):
    """A section in metres with 30 micron noise, and the same section in millimetres."""
    y = np.linspace(-0.05, 0.05, 401)
    exact = Parabola(0.1)
    noise = rng.normal(0, 30e-6, y.size)
    metres = Table(y, exact.b(y) + noise)
    millimetres = Table(1e3 * y, 1e3 * (exact.b(y) + noise))
    yi = np.linspace(-0.04, 0.04, 41)
    assert np.max(np.abs(metres.b(yi) - exact.b(yi))) < 20e-6
    np.testing.assert_allclose(1e3 * metres.b(yi), millimetres.b(1e3 * yi), rtol=1e-6,
                               atol=1e-6)
    np.testing.assert_allclose(metres.b_y(yi), exact.b_y(yi), atol=0.02 * exact.b_y(0.04))
