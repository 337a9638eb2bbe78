"""The slope of the circle fit's angle law at f_r (issue 26), against the exact circles.

Independent derivation: a viscous mode's mobility Y = i w A / (w_r^2 - w^2 + 2 i xi w_r w) has
1/Y = 2 xi w_r / A - i (w_r^2 - w^2) / (w A), a constant real part, so Y lies on the circle through
0 with centre A / (4 xi w_r); a hysteretic mode's receptance H = A / (w_r^2 - w^2 + i eta w_r^2)
has a constant imaginary part of 1/H, centre -i A / (2 eta w_r^2). The angle swept at the centre
is differentiated numerically at f_r and compared with :func:`angle_law_slope` (4 / (eta f_r),
with eta = 2 xi for the viscous form; the code had 2 / (eta f_r) there before).
"""

import numpy as np
import pytest

from beltid.signal.circle_fit import angle_law_slope

TWO_PI = 2 * np.pi


def _angle(z, c):
    return np.unwrap(np.angle(np.asarray(z) - c))


@pytest.mark.parametrize("fr, xi", [(62.4, 0.0026), (189.0, 0.008), (10.0, 0.05)])
def test_viscous_slope_is_that_of_the_exact_mobility_circle(fr, xi):
    wr, A = TWO_PI * fr, 1.7
    h = 1e-6 * fr
    f = fr + np.array([-h, h])
    w = TWO_PI * f
    Y = 1j * w * A / (wr**2 - w**2 + 2j * xi * wr * w)
    c = A / (4 * xi * wr)
    np.testing.assert_allclose(abs(Y - c), c, rtol=1e-9)          # on the circle
    slope = -np.diff(_angle(Y, c))[0] / (2 * h)                    # passive: clockwise sweep
    assert angle_law_slope(fr, 2 * xi) == pytest.approx(slope, rel=1e-6)
    assert slope == pytest.approx(2.0 / (xi * fr), rel=1e-6)       # 2x the old 2/(eta f_r)


@pytest.mark.parametrize("fr, eta", [(62.4, 0.0052), (125.0, 0.02)])
def test_hysteretic_slope_is_that_of_the_exact_receptance_circle(fr, eta):
    wr, A = TWO_PI * fr, 0.9
    h = 1e-6 * fr
    w = TWO_PI * (fr + np.array([-h, h]))
    H = A / (wr**2 - w**2 + 1j * eta * wr**2)
    c = -1j * A / (2 * eta * wr**2)
    np.testing.assert_allclose(abs(H - c), abs(c), rtol=1e-9)
    slope = -np.diff(_angle(H, c))[0] / (2 * h)
    assert angle_law_slope(fr, eta) == pytest.approx(slope, rel=1e-6)
