"""Contact identification: the surface's stiffness and rate from the measured tool position.

In contact the force is f = k_e (x - x_e(t)), x the tool's measured position along the normal
(/ee_pose, paired with the wrench by stamp) and x_e(t) the surface's. Over a short window the
surface moves at a near-constant rate, x_e(t) ~ x_e(now) + v_e s with s = t - now <= 0, so

    f = k_e xi + b + c s,    xi = x - x_touch,  b = k_e (x_touch - x_e(now)),  c = -k_e v_e,

linear in theta = (k_e, b, c). `identify_step` fits theta by exponentially forgotten least
squares (window `tau`) over the samples since the touch, from the sums

    M = sum w [xi, 1, s]^T [xi, 1, s],   r = sum w f [xi, 1, s],   sum w f^2,

kept in the local time s (each step shifts them by dt). Why positions, not rates: f' and x'
by differences amplify the sensor's noise by sqrt(2)/dt (0.05 N of noise is 35 N/s a sample
at 500 Hz), the fit on positions averages it instead.

k_e and v_e separate only when the tool's own rate has changed inside the window (else xi is a
line in s and only k_e (x' - v_e) is seen: the ambiguity that makes a surface coming toward the
tool look stiffer than it is). The fit's k^ is taken only when its standard error,
sigma sqrt((M^-1)_00) with sigma^2 the residual variance (no less than `resolution`^2), is below
`rel_err` of k^ and k^ > 0; while contact lasts the largest k^ taken is held, so the excitation
the touch gives is kept when the tool settles. Why the largest, not the last: the standard error
sees the sensor's noise, not the model's error, and a surface that accelerates is outside the
model. Once the tool follows it, the tool's motion beyond a line in s is the surface's curvature
(1.4 um over the window on the sine at 9,587 N/m), and a fit taken then is biased low: 3,562 N/m
held for 14 s there, against 9,450-9,610 at the touch; the damping floor 0.06 k^ fell to
214 N*s/m, a third of what the arm needs, and the force loop rang at 12 Hz (up to 0.33 N above a
1 N f_r). A k^ too high only over-damps: the safe side of a floor. Given that k^, v_e comes from
the two-parameter fit of (b, c) on the same sums: the slope of the surface position x - f / k^
over the window, exact for a surface at a constant rate (no lag on an incline). Out of contact
everything restarts.

The controller (`controller_kernel`) takes the fit's k^ for its damping floors and moves v_e to
the fitted rate over bandwidth_tau: on a perfect arm the fitted rate can be taken at once (no
overshoot at 1 N up to 9,587 N/m, tests/vuf_bringup/test_perfect_arm.py), but the simulated
arm's joint loop is softer than a stiff surface (0.33 mm/N against 0.10 mm/N at 9,587 N/m) and a
step of v_e makes it spring back off the surface (docs/robustness.md).
"""
from __future__ import annotations

import math

from vuf_msgs_py.jit import kernel

# the sums' layout (one slice of the controller state, `controller_kernel.S_ID`)
(I_XX, I_X1, I_XS, I_11, I_1S, I_SS, I_FX, I_F1, I_FS, I_FF, I_X_TOUCH, I_K) = range(12)
NI = 12
FIELDS = ("id_xx", "id_x1", "id_xs", "id_11", "id_1s", "id_ss", "id_fx", "id_f1", "id_fs", "id_ff", "id_x_touch",
          "id_k")


@kernel
def identify_step(prev, out, f, x, contact, tau, rel_err, resolution, dt):
    """One sample into the sums (prev -> out, both NI long); returns (k^, v_e^, valid).
    `x` NaN (no measured position) or out of contact: the sums restart, nothing valid."""
    if not contact or math.isnan(x) or math.isinf(x):
        for i in range(NI):
            out[i] = 0.0
        return 0.0, 0.0, False
    if prev[I_11] == 0.0:
        for i in range(NI):
            out[i] = 0.0
        out[I_X_TOUCH] = x
    else:
        a = math.exp(-dt / tau)
        # the old samples' s moves back by dt, then they fade by a
        out[I_XX] = a * prev[I_XX]
        out[I_X1] = a * prev[I_X1]
        out[I_XS] = a * (prev[I_XS] - dt * prev[I_X1])
        out[I_11] = a * prev[I_11]
        out[I_1S] = a * (prev[I_1S] - dt * prev[I_11])
        out[I_SS] = a * (prev[I_SS] - 2.0 * dt * prev[I_1S] + dt * dt * prev[I_11])
        out[I_FX] = a * prev[I_FX]
        out[I_F1] = a * prev[I_F1]
        out[I_FS] = a * (prev[I_FS] - dt * prev[I_F1])
        out[I_FF] = a * prev[I_FF]
        out[I_X_TOUCH] = prev[I_X_TOUCH]
        out[I_K] = prev[I_K]
    xi = x - out[I_X_TOUCH]
    out[I_XX] += xi * xi
    out[I_X1] += xi
    out[I_11] += 1.0
    out[I_FX] += f * xi
    out[I_F1] += f
    out[I_FF] += f * f
    k_fit = _fit_stiffness(out, rel_err, resolution)
    if k_fit > out[I_K]:
        out[I_K] = k_fit
    k = out[I_K]
    c11 = out[I_11] * out[I_SS] - out[I_1S] * out[I_1S]
    if k <= 0.0 or c11 <= 0.0:
        return k, 0.0, False
    # (b, c) given k: [[S11, S1s], [S1s, Sss]] (b, c) = (Sf - k Sx, Sfs - k Sxs)
    c = (out[I_11] * (out[I_FS] - k * out[I_XS]) - out[I_1S] * (out[I_F1] - k * out[I_X1])) / c11
    return k, -c / k, True


@kernel
def _fit_stiffness(m, rel_err, resolution):
    """k^ of the three-parameter fit when its standard error is below rel_err k^, else 0."""
    n = m[I_11]
    if n < 4.0:
        return 0.0
    # cofactors of the symmetric M = [[xx, x1, xs], [x1, 11, 1s], [xs, 1s, ss]]
    c00 = m[I_11] * m[I_SS] - m[I_1S] * m[I_1S]
    c01 = m[I_XS] * m[I_1S] - m[I_X1] * m[I_SS]
    c02 = m[I_X1] * m[I_1S] - m[I_XS] * m[I_11]
    det = m[I_XX] * c00 + m[I_X1] * c01 + m[I_XS] * c02
    if not det > 0.0:
        return 0.0
    c11 = m[I_XX] * m[I_SS] - m[I_XS] * m[I_XS]
    c12 = m[I_X1] * m[I_XS] - m[I_XX] * m[I_1S]
    c22 = m[I_XX] * m[I_11] - m[I_X1] * m[I_X1]
    r0, r1, r2 = m[I_FX], m[I_F1], m[I_FS]
    k = (c00 * r0 + c01 * r1 + c02 * r2) / det
    b = (c01 * r0 + c11 * r1 + c12 * r2) / det
    c = (c02 * r0 + c12 * r1 + c22 * r2) / det
    sse = m[I_FF] - (k * r0 + b * r1 + c * r2)
    var = sse / (n - 3.0)
    if var < resolution * resolution:
        var = resolution * resolution
    se = math.sqrt(var * c00 / det)
    return k if k > 0.0 and se < rel_err * k else 0.0
