"""An independent float64 NumPy reference of the cart-pole, written from the notes' pseudocode.

Scalar Python loops over poles, no code shared with ``physics/``.
"""

import math

import numpy as np

G, MC, MUC, MUP = -9.8, 1.0, 0.0005, 0.000002
SINGLE = [(0.1, 0.5)]
DOUBLE = [(0.1, 0.5), (0.01, 0.05)]


def deriv(s, force, poles, muc=MUC, mup=MUP, g=G, mc=MC):
    sum_f = 0.0
    sum_m = 0.0
    for i, (m, l) in enumerate(poles):
        th, thd = s[2 + 2 * i], s[3 + 2 * i]
        c, sn = math.cos(th), math.sin(th)
        fr = mup * thd / (m * l)
        sum_f += m * l * thd * thd * sn + 0.75 * m * c * (fr + g * sn)
        sum_m += m * (1.0 - 0.75 * c * c)
    sgn = 1.0 if s[1] >= 0 else -1.0
    xdd = (force - muc * sgn + sum_f) / (mc + sum_m)
    out = [s[1], xdd]
    for i, (m, l) in enumerate(poles):
        th, thd = s[2 + 2 * i], s[3 + 2 * i]
        thdd = -0.75 * (xdd * math.cos(th) + g * math.sin(th) + mup * thd / (m * l)) / l
        out += [thd, thdd]
    return np.array(out)


def rk4(s, force, poles, h=0.01, **kw):
    k1 = deriv(s, force, poles, **kw)
    k2 = deriv(s + 0.5 * h * k1, force, poles, **kw)
    k3 = deriv(s + 0.5 * h * k2, force, poles, **kw)
    k4 = deriv(s + h * k3, force, poles, **kw)
    return s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def step(s, force, poles, **kw):
    s = np.asarray(s, dtype=np.float64)
    return rk4(rk4(s, force, poles, **kw), force, poles, **kw)


def force_from_output(y):
    f = (y - 0.5) * 20.0
    if 0 <= f < 0.0390625:
        f = 0.0390625
    elif -0.0390625 < f < 0:
        f = -0.0390625
    return f
