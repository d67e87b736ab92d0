"""ControllerParams: one dataclass for every impedance strategy (constant, vuf_mraic, ftsmc).

Each field carries metadata {"range": (lo, hi), "description", "unit"} (and "choices" for
strings); the impedance_controller node turns them into ParameterDescriptors.  Every choice the
paper leaves open is a field here, with its default stated in the description.  `m`, `d`, `k`
hold m, d0, k0 in every strategy.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields, replace
from typing import Any, Dict, Tuple

from .mrac import spr_reason
from .rulebase import available_rule_bases, load_rule_base
from .vuf import SIGMA_IN_DEFAULT, SIGMA_OUT_DEFAULT

STRATEGIES: Tuple[str, ...] = ("constant", "vuf_mraic", "ftsmc")
VUF_MODES: Tuple[str, ...] = ("offset", "integrate")
GUARD_MODES: Tuple[str, ...] = ("off", "monitor", "enforce")
BETA2_SOURCES: Tuple[str, ...] = ("ec", "e")


def _p(default: Any, lo: float | None = None, hi: float | None = None, unit: str = "",
       description: str = "", choices: Tuple[str, ...] | None = None) -> Any:
    meta: Dict[str, Any] = {"description": description, "unit": unit}
    if choices is not None:
        meta["choices"] = choices
    else:
        meta["range"] = (lo, hi)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class ControllerParams:
    # --- all strategies -------------------------------------------------------------------
    strategy: str = _p("vuf_mraic", choices=STRATEGIES,
                       description="impedance strategy; may change between steps (bumpless: "
                                   "delta_x and its rate carry over)")
    m: float = _p(2.0, 1e-3, 1e3, "kg", "impedance inertia m (Eq. 1 / Eq. 30)")
    d: float = _p(40.0, 1e-3, 1e5, "N*s/m", "damping: d (constant) or d0 (vuf_mraic base value)")
    k: float = _p(0.0, 0.0, 1e5, "N/m", "stiffness: k (constant) or k0 (vuf_mraic base value)")
    f_r: float = _p(5.0, 0.0, 500.0, "N", "desired contact force, used when the inputs carry none")
    fdot_tau: float = _p(0.01, 1e-4, 1.0, "s",
                         "time constant of the filtered derivative df/dt = s/(tau s + 1) f (default 0.01 s)")
    contact_force: float = _p(0.05, 0.0, 100.0, "N",
                              "contact threshold: below it MRAC and the FTSMC integral do not "
                              "adapt (anti-windup before contact; default 0.05 N)")
    delta_x_limit: float = _p(0.5, 1e-4, 10.0, "m", "bound on |delta_x| (default 0.5 m)")
    # --- vuf_mraic: FC1 / FC2 -------------------------------------------------------------
    mode: str = _p("integrate", choices=VUF_MODES,
                   description="how FC2's normalised outputs act (Eq. 30): integrate (default): relative "
                               "rates in contact, dd/dt = g_d d delta_d, dk/dt = g_k k delta_k (the paper's "
                               "'incremental values'); offset: d = d0 (1 + fc2_scale delta_d), "
                               "k = k0 (1 + fc2_scale delta_k)")
    rule_base: str = _p("mirrored", choices=available_rule_bases(),
                        description="FC2 rule base: a shipped name (mirrored = Table 1 with its e < 0 half "
                                    "mirrored, default, see rules/mirrored.yaml; table1 = Table 1 as printed; "
                                    "prose = rules 1-4) or a path to a YAML file")
    grid_points: int = _p(1001, 11, 100001, "",
                          "output grid points of the fuzzy centroids (default 1001)")
    f_ref_min: float = _p(0.5, 1e-3, 1e3, "N",
                          "the fuzzy inputs are relative to f_ref = max(|f_r|, f_ref_min): e_n = e / f_ref, "
                          "ec_n = fc2_gain_ec ec / f_ref (default 0.5 N)")
    fc1_gain_e: float = _p(6.0, 0.0, 1e4, "", "FC1 input gain: x1 = gain * |e_n|, clipped to [0, 6] "
                           "(default 6: |e| = f_r is B)")
    fc1_gain_ec: float = _p(6.0, 0.0, 1e4, "",
                            "FC1 input gain: x2 = gain * |ec_n|, clipped to [0, 6] (default 6)")
    fc1_sigma_in: float = _p(SIGMA_IN_DEFAULT, 0.05, 10.0, "",
                             "sigma of FC1's input Gaussians S, M, B at 0, 3, 6 (default 1.274: "
                             "neighbours cross at 0.5)")
    fc1_sigma_out: float = _p(SIGMA_OUT_DEFAULT, 0.01, 2.0, "",
                              "sigma of FC1's output Gaussians at 0, 0.5, 1 (default 0.2123: cross at 0.5)")
    alpha_floor: float = _p(0.05, 1e-4, 1.0, "", "floor of alpha = max(alpha1, alpha2) (default 0.05)")
    omega: float = _p(0.01, 1e-6, 100.0, "",
                      "omega of Eq. 24, beta_i = |x_i| / 5 + omega on FC2's inputs x_1 = 5 e_n, "
                      "x_2 = 5 ec_n (default 0.01)")
    beta2_source: str = _p("ec", choices=BETA2_SOURCES,
                           description="input feeding beta2 (delta_k's output scale): ec (default, Eq. 24: "
                                       "beta_i from the i-th input) or e")
    fc2_gain_ec: float = _p(0.1, 0.0, 1e4, "s",
                            "time scale lambda of the force rate: ec_n = lambda ec / f_ref, so a force that "
                            "would close the error within lambda is a large ec (default 0.1 s)")
    fc2_scale: float = _p(0.25, 0.0, 1.0, "",
                          "offset mode: d = d0 (1 + fc2_scale delta_d), delta_d in [-3 beta, 3 beta] "
                          "(default 0.25)")
    g_d: float = _p(8.0, 0.0, 1e4, "1/s", "integrate mode: dd/dt = g_d d delta_d in contact (default 8)")
    g_k: float = _p(0.0, 0.0, 1e4, "1/s", "integrate mode: dk/dt = g_k k delta_k in contact (default 0: "
                    "off, k stays k0, because on a moving surface the spring k delta_x pushes into the "
                    "surface once it passes the reference (delta_x < 0) and the rules then drive k to "
                    "k_max: measured in docs/robustness.md; k0 = 0 keeps k = 0)")
    approach_damping: float = _p(500.0, 0.0, 1e5, "N*s/m",
                                 "contact search: out of contact the damping is at least this, so the tool "
                                 "approaches at u / d <= f_r / approach_damping (default 500: 2 mm/s at f_r = 1 N; "
                                 "critically damped first contact up to k_e = 31,000 N/m with m = 2; 0 = off)")
    approach_speed: float = _p(0.01, 0.0, 10.0, "m/s",
                               "contact search: out of contact d >= |u| / approach_speed, so the tool never "
                               "approaches faster than this (default 0.01 m/s; 0 = no cap)")
    bandwidth_tau: float = _p(0.06, 0.0, 10.0, "s",
                              "in contact d >= bandwidth_tau * k^, k^ the contact stiffness the loop sees "
                              "(vuf.stiffness_seen or the surface fit): the force loop k^ / d stays below "
                              "1 / bandwidth_tau; the fitted surface rate reaches v_e over it too "
                              "(default 0.06 s; 0 = off)")
    surface_rate_tau: float = _p(0.1, 0.0, 100.0, "s",
                                 "in contact the damping acts on delta_x' - v_e, v_e = delta_x' - f' / k^ "
                                 "low-passed over this (the surface's own rate: vuf.surface_rate; default "
                                 "0.1 s; 0 = off, Eq. 30 as printed)")
    zeta_min: float = _p(1.0, 0.0, 10.0, "",
                         "in contact d >= zeta_min * 2 sqrt(m k^): no less than this damping ratio of the "
                         "impedance on the stiffness seen (default 1: critically damped; 0 = off)")
    stiffness_tau: float = _p(0.05, 1e-3, 10.0, "s", "window of the stiffness estimate k^ (default 0.05 s)")
    surface_id_rel_err: float = _p(0.1, 0.0, 1.0, "",
                                   "with the tool's measured position (/ee_pose x, paired by stamp), k^ and the "
                                   "surface's rate come from the fit f = k_e (x - x_e(t)) over stiffness_tau "
                                   "(surface_id) once the standard error of its k^ is below this fraction of k^; "
                                   "v_e then follows the fitted rate low-passed over bandwidth_tau (default 0.1; "
                                   "0 = off: k^ and v_e from the commanded rate alone)")
    surface_id_resolution: float = _p(0.005, 1e-6, 10.0, "N",
                                      "the force resolution the fit assumes at least (its residual's floor), so "
                                      "a noise-free sensor needs real excitation too (default 0.005 N)")
    d_min: float = _p(5.0, 1e-3, 1e5, "N*s/m", "lower bound of the adapted damping (> 0; default 5)")
    d_max: float = _p(5000.0, 1e-3, 1e6, "N*s/m", "upper bound of the adapted damping (default 5000)")
    k_max: float = _p(5000.0, 0.0, 1e6, "N/m", "upper bound of the adapted stiffness (k >= 0; default 5000)")
    # --- vuf_mraic: MRAC (Eqs. 14-19) ---------------------------------------------------
    mrac_gamma: float = _p(2.0, 0.0, 1e4, "1/s",
                           "adaptation gain Gamma of dk_a/dt = -Gamma r e_d / (eps + r^2) (normalised; "
                           "default 2)")
    mrac_epsilon: float = _p(0.1, 1e-9, 1e4, "N^2", "eps of the normalised adaptation (default 0.1 N^2)")
    mrac_zeta: float = _p(1.0, 0.05, 10.0, "", "reference model damping ratio zeta (default 1)")
    mrac_omega_m: float = _p(4.0, 0.01, 1e3, "rad/s", "reference model natural frequency (default 4; "
                             "with zeta, 2 zeta omega_m >= 2 for strict positive realness)")
    k_a_min: float = _p(0.05, 1e-3, 1e3, "", "lower bound of the MRAC gain k_a (> 0: u = k_a f_r never "
                        "pulls; default 0.05)")
    k_a_max: float = _p(20.0, 1e-3, 1e3, "", "upper bound of the MRAC gain k_a (default 20)")
    mrac_leak_tau: float = _p(0.2, 1e-3, 1e3, "s",
                              "out of contact k_a relaxes toward 1 with this time constant, so a tool that "
                              "lost contact comes back (default 0.2 s)")
    # --- stability guard (Section 3.3) ------------------------------------------------------
    guard_mode: str = _p("monitor", choices=GUARD_MODES,
                         description="off; monitor (count violations, default); enforce (rate-limit each "
                                     "step of d, k so that both conditions hold: decreases pass, increases "
                                     "are scaled back to the 2 psi K budget)")
    guard_psi: float = _p(1.0, 1e-6, 1e4, "1/s",
                          "psi of D >= psi m and dK/dt + psi dD/dt - 2 psi K <= 0 (default 1)")
    # --- ftsmc (reconstruction of the paper's reference [15]) ---------------------------
    ftsmc_beta: float = _p(8.0, 1e-3, 1e4, "", "beta_s of s = sigma + |e|^(p/q) sign(e) / beta_s (default 8)")
    ftsmc_k1: float = _p(2.0, 0.0, 1e4, "1/s", "linear reaching gain k1 (default 2)")
    ftsmc_phi: float = _p(2.0, 1e-6, 1e4, "N*s", "boundary layer phi of sat(s / phi) (default 2)")
    ftsmc_k_max: float = _p(5.0, 0.0, 1e4, "N", "upper bound K_max of the switching gain (default 5)")
    ftsmc_k_rate: float = _p(0.1, 0.0, 1e4, "1/s",
                             "K_sw adaptation rate: dK/dt = rate * K_max * fuzzy output in [-1, 1] (default "
                             "0.1; faster adaptation limit-cycles against the sigma loop on moving walls)")
    ftsmc_s_scale: float = _p(1.0, 1e-6, 1e4, "N*s", "|s| that counts as 'large' for the K_sw fuzzy system")
    ftsmc_sdot_scale: float = _p(5.0, 1e-6, 1e6, "N^2*s", "s * ds/dt that counts as 'large' (default 5)")
    ftsmc_e_eps: float = _p(0.2, 1e-6, 100.0, "N",
                            "|e| below which |e|^(1 - p/q) is held at eps^(1 - p/q) (default 0.2 N)")
    ftsmc_k_e_hat: float = _p(640.0, 1.0, 1e7, "N/m",
                              "rough environment stiffness estimate (default 640); the loop gain scales with "
                              "k_e / k_e_hat: on the arm it settles at 5x, limit-cycles at 10x (0.35 N rms) "
                              "and 15.6x (0.9 N rms, k_e = 10000 at the default), and rises slowly below 0.3x")
    ftsmc_xe_dot_hat: float = _p(0.0, -10.0, 10.0, "m/s", "rough surface velocity estimate (default 0)")
    ftsmc_v_max: float = _p(0.2, 1e-4, 10.0, "m/s", "bound on the commanded offset rate in contact (default 0.2)")
    ftsmc_v_approach: float = _p(0.01, 1e-4, 10.0, "m/s",
                                 "bound on the commanded offset rate out of contact: the approach speed "
                                 "(default 0.01 m/s; sets the impact, k_e * v, on a stiff surface)")
    ftsmc_int_band: float = _p(0.1, 0.0, 1.0, "",
                               "sigma starts integrating, after a touch, once |e| <= this fraction of "
                               "|f_r| (anti-windup through the rise; default 0.1)")
    ftsmc_sigma_max: float = _p(50.0, 1e-3, 1e6, "N*s", "bound on sigma = integral of e (default 50)")

    def validate(self) -> "ControllerParams":
        """Raise ValueError naming the field, its value and what was expected; return self."""
        for f in fields(self):
            value = getattr(self, f.name)
            meta = f.metadata
            if "choices" in meta:
                if value not in meta["choices"] and not (f.name == "rule_base" and isinstance(value, str)
                                                         and os.path.isfile(value)):
                    extra = " or a path to an existing YAML file" if f.name == "rule_base" else ""
                    raise ValueError(f"{f.name}={value!r}: expected one of {meta['choices']}{extra}")
                continue
            lo, hi = meta["range"]
            kind = int if f.type in ("int", int) else float
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    (kind is int and not float(value).is_integer()):
                raise ValueError(f"{f.name}={value!r}: expected a {kind.__name__} in [{lo}, {hi}]")
            if not math.isfinite(value) or not lo <= value <= hi:
                raise ValueError(f"{f.name}={value!r}: expected a finite value in [{lo}, {hi}]"
                                 f"{' ' + meta['unit'] if meta['unit'] else ''}")
        self._validate_relations()
        return self

    def _validate_relations(self) -> None:
        if self.d_min > self.d_max:
            raise ValueError(f"d_min={self.d_min!r}: expected <= d_max={self.d_max!r}")
        if self.k_a_min > self.k_a_max:
            raise ValueError(f"k_a_min={self.k_a_min!r}: expected <= k_a_max={self.k_a_max!r}")
        if not self.k_a_min <= 1.0 <= self.k_a_max:
            raise ValueError(f"k_a_min={self.k_a_min!r}, k_a_max={self.k_a_max!r}: the interval must hold "
                             f"k_a = 1 (the start and out-of-contact value)")
        reason = spr_reason(self.mrac_zeta, self.mrac_omega_m)
        if reason:
            raise ValueError(f"mrac_zeta={self.mrac_zeta!r}, mrac_omega_m={self.mrac_omega_m!r}: {reason}")
        if self.rule_base not in available_rule_bases():
            try:
                load_rule_base(self.rule_base)
            except ValueError as exc:
                raise ValueError(f"rule_base={self.rule_base!r}: {exc}") from exc

    def with_changes(self, **changes: Any) -> "ControllerParams":
        """A validated copy with some fields changed (the node's parameter callback uses this)."""
        unknown = [name for name in changes if name not in self.field_names()]
        if unknown:
            raise ValueError(f"unknown controller parameter(s) {unknown}")
        return replace(self, **changes).validate()

    @classmethod
    def field_names(cls) -> Tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def metadata(cls) -> Dict[str, Dict[str, Any]]:
        """name -> {default, type, range | choices, description, unit}, for ParameterDescriptors."""
        out = {}
        for f in fields(cls):
            entry = dict(f.metadata)
            entry["default"] = f.default
            entry["type"] = {"str": "string", "int": "integer", "float": "double"}.get(str(f.type), str(f.type))
            out[f.name] = entry
        return out
