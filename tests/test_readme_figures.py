"""The figures the README and the docs/ pages quote, recomputed: a stale one fails here.

Each check finds a figure in README.md or a page of docs/ by the words around it (whitespace
folded, so a figure may move across a line break) and compares it with the value this checkout
computes:

- about the experiments: the metrics (``Outcome.metrics``) of the experiments as
  ``python -m cosim report`` runs them (no overrides; ``paper_runs`` runs each once per session);
- about the design, the timing and the force law: ``maglev.analysis`` (eigenvalues of the
  linear discrete closed loop as the controller implements it), ``maglev.design``,
  ``maglev.magnet``, ``maglev.closed_loop``.

Tolerance: a page's figure must be the computed value rounded to the digits the page
prints, i.e. within half a unit of its last digit (plus 1e-9 of it, for the last bits of a
value on a rounding boundary). A figure the pages no longer contain fails too: update the page
and this file together.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

import paper_runs
from maglev import analysis, magnet
from maglev.closed_loop import run as plain_run
from maglev.controller import MaglevController
from maglev.design import OBSERVER_SPEEDS, kessler_coefficients, kessler_poles
from maglev.modes import GAP_LENGTH, SEMI_ZERO_POWER, ZERO_POWER
from maglev.parameters import G, MagnetParameters
from maglev.timing import GAUSS_SEIDEL, JACOBI

ROOT = Path(__file__).resolve().parent.parent
#: The pages that quote figures: the README and docs/ (the benchmark's result files are timings).
PAGES = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").rglob("*.md") if "results" not in p.parts)]
TEXT = " ".join(" ".join(p.read_text(encoding="utf-8").split()) for p in PAGES)
P = MagnetParameters()
NUM = r"(-?\d+(?:\.\d+)?)"


def quoted(pattern: str) -> list[str]:
    """The numbers (groups ``NUM``) of ``pattern`` in the pages; fails if none has it.

    ``pattern`` is literal text with ``{}`` where a number stands.
    """
    parts = pattern.split("{}")
    regex = NUM.join(re.escape(p) for p in parts)
    m = re.search(regex, TEXT)
    assert m, (f"neither README.md nor docs/ says {pattern!r} any more: update the page and "
               f"tests/test_readme_figures.py together")
    return list(m.groups())


def assert_figure(text: str, value: float, what: str) -> None:
    """``text`` (as printed on a page) is ``value`` rounded to the digits printed."""
    decimals = len(text.partition(".")[2])
    half = 0.5 * 10.0 ** -decimals
    assert abs(float(text) - value) <= half * (1.0 + 1e-9), (
        f"the docs say {what} = {text}; this checkout computes {value:.{decimals + 3}f}")


def check(pattern: str, *values_and_names) -> None:
    """Each number of ``pattern`` in the pages against its (value, what)."""
    texts = quoted(pattern)
    assert len(texts) == len(values_and_names)
    for text, (value, what) in zip(texts, values_and_names):
        assert_figure(text, value, what)


# -- the experiments (co-simulated FMUs) --------------------------------------------------

@pytest.fixture(scope="module")
def metrics(fmu_dir, tmp_path_factory):
    """name -> the metrics of that experiment's full run (as in results/report.md)."""
    out = tmp_path_factory.mktemp("paper")

    def get(name):
        o = paper_runs.outcome(name, fmu_dir, out)
        assert o.ok, [f.measured for f in o.findings if not f.ok]
        return o.metrics
    return get


@pytest.mark.slow
def test_experiment_table(metrics):
    m = metrics("fig6")
    check("a steady gap error under 1 kg only without it ({} mm; {} um with it)",
          (1e3 * m["err_loaded_a"], "fig6 gap error without the integral [mm]"),
          (1e6 * max(abs(m["err_unloaded_b"]), abs(m["err_loaded_b"])), "fig6 gap error with it [um]"))
    m = metrics("fig7")
    check("where the magnets alone hold the load ({} mm = the force law's; the paper's 4.2 mm is below "
          "even the linear model's {} mm)",
          (1e3 * m["z_after"], "fig7 gap under 20 N [mm]"), (1e3 * m["z_linear"], "fig7 linear model's gap [mm]"))
    assert_figure(quoted("({} mm = the force law's")[0], 1e3 * m["z_predicted"], "fig7 force law's gap [mm]")
    m = metrics("fig9")
    check("takes an offset under 20 N ({} mm/s)", (1e3 * m["offset_a"], "fig9 Luenberger rate offset [mm/s]"))
    check("and it estimates the force ({} N)", (m["Fd_hat_b"], "fig9 force estimate [N]"))
    m = metrics("fig12")
    check("semi-zero-power vibrates less than zero-power ({} vs {} um), with more current ({} vs {} A)",
          (1e6 * m["z_amp_semi"], "fig12 gap amplitude, semi-zero-power [um]"),
          (1e6 * m["z_amp_zero"], "fig12 gap amplitude, zero-power [um]"),
          (m["i_amp_semi"], "fig12 current amplitude, semi-zero-power [A]"),
          (m["i_amp_zero"], "fig12 current amplitude, zero-power [A]"))
    m = metrics("fig19")
    check("5 -> 7 mm step under 10 % overshoot ({} %)", (100 * m["overshoot"], "fig19 overshoot [%]"))
    m = metrics("fig20")
    check("the gap shrinks to the magnets' equilibrium ({} mm)", (1e3 * m["z_end"], "fig20 gap under 1 kg [mm]"))
    m = metrics("fig21")
    for k in (1, 4):
        check("those close their gaps ({} mm)", (1e3 * m[f"gap{k}_loaded"], f"fig21 gap of pole {k} [mm]"))


@pytest.mark.slow
def test_modelling_decisions_quote_the_experiments(metrics):
    m7 = metrics("fig7")
    check("zero-power control under 20 N settles at {} mm (the paper's Fig. 7: 4.2 mm; the linear model: {} mm)",
          (1e3 * m7["z_after"], "fig7 gap [mm]"), (1e3 * m7["z_linear"], "linear model's gap [mm]"))
    check("A 5 mm to 7 mm step overshoots by {} %", (100 * metrics("fig19")["overshoot"], "fig19 overshoot [%]"))


@pytest.mark.slow
def test_bode_agreement(metrics):
    m = [metrics(n) for n in ("fig13", "fig14")]
    check("Points and curves agree within {} dB and {} degrees",
          (max(x["max_error_dB"] for x in m), "Figs. 13, 14: largest magnitude error [dB]"),
          (max(x["max_error_deg"] for x in m), "Figs. 13, 14: largest phase error [deg]"))


# -- the design, the timing, the force law (no co-simulation) ------------------------------

def test_timing_eigenvalues():
    """A design for the wrong master: the largest |eigenvalue| of maglev.analysis's closed loop."""
    def rho(mode, delay_steps, order):
        return analysis.closed_loop(mode, order=order,
                                    controller=MaglevController(delay_steps=delay_steps)).spectral_radius()
    modes = (GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER)
    unstable = [rho(m, 1, GAUSS_SEIDEL) for m in modes]
    assert min(unstable) > 1.0
    check("unstable (largest discrete eigenvalue of the linear closed loop, `maglev.analysis`: {} to {} by mode)",
          (min(unstable), "delay_steps = 1 under Gauss-Seidel, smallest over the modes"),
          (max(unstable), "delay_steps = 1 under Gauss-Seidel, largest over the modes"))
    matched = {m: rho(m, 0, GAUSS_SEIDEL) for m in modes}
    check("keeps less margin ({} in gap-length and {} in zero-power control, against {} with the matching design",
          (rho(GAP_LENGTH, 0, JACOBI), "delay_steps = 0 under Jacobi, gap-length"),
          (rho(ZERO_POWER, 0, JACOBI), "delay_steps = 0 under Jacobi, zero-power"),
          (matched[GAP_LENGTH], "the matching design, gap-length"))
    assert_figure(quoted("against {} with the matching design")[0], matched[ZERO_POWER],
                  "the matching design, zero-power")
    szp = rho(SEMI_ZERO_POWER, 0, JACOBI)
    lpf = math.exp(-2.0 * math.pi * MaglevController().config.fc * MaglevController().config.Ts)
    assert abs(szp - lpf) < 1e-5 and abs(matched[SEMI_ZERO_POWER] - lpf) < 1e-5   # the filter's own pole
    check("the low-pass filter's own pole, {}, either way", (szp, "semi-zero-power, delay_steps = 0 under Jacobi"))


def test_design_figures():
    wc = abs(kessler_poles(4, MaglevController().config.tau)[0])
    check("the Kessler poles (|s| = {} rad/s at tau = 0.05 s)", (wc, "|s| of the Kessler poles [rad/s]"))
    check("and the observer's ({} to {} times faster)",
          (min(OBSERVER_SPEEDS), "slowest observer pole / |s|"), (max(OBSERVER_SPEEDS), "fastest observer pole / |s|"))
    # Kessler's linear step response: the command through the integrator only, 1 / (a_4 s^4 + ... + 1)
    a = kessler_coefficients(4, MaglevController().config.tau)
    t = np.linspace(0.0, 1.0, 100_001)
    _, y = scipy.signal.step((1.0, a[::-1]), T=t)
    check("(Kessler's linear response: {} %)", (100 * (y.max() - 1.0), "Kessler's overshoot [%]"))


@pytest.mark.slow
def test_large_step_overshoot():
    """4 mm -> 10 mm on the plain-Python closed loop (the controller and plant of the FMUs)."""
    start, target, t_step = 4e-3, 10e-3, 0.8
    r = plain_run(2.0, z_ref=lambda t: start if t < t_step else target)
    overshoot = float((r.z[r.time > t_step] - target).max()) / (target - start)
    check("4 mm to 10 mm by {} %", (100 * overshoot, "4 -> 10 mm overshoot [%]"))


def test_force_law_figures():
    f_raw = 4.0 * magnet.pole_force(P.with_(k_force=1.0), P.z0, 0.0)
    check("Eq. (3) with Table 1 gives {} N of permanent-magnet force at z0 = {} mm",
          (f_raw, "eq. (3) force at z0 [N]"), (1e3 * P.z0, "z0 [mm]"))
    check("the magnet weighs m g = {} N", (P.m * G, "m g [N]"))
    check("`k_force` = m g / f_z(z0, 0) = {}", (P.m * G / f_raw, "k_force"))
    K_A, K_B = magnet.force_slopes(P, P.z0, 0.0)
    check("its current carries the force (1/K_B = {} A/N)", (1.0 / K_B, "1/K_B [A/N]"))
    check("the magnet moves instead (1/K_A = {} um/N)", (1e6 / K_A, "1/K_A [um/N]"))
    check("the flux reversal at -E_PM / N = {} A (default limit {} A)",
          (-P.E_PM / P.N, "flux reversal current [A]"), (MaglevController().config.i_min, "default i_min [A]"))
    check("Each tilt then behaves like the vertical degree of freedom with the mass J / d^2 = {} kg",
          (P.J_alpha / P.d ** 2, "J / d^2 [kg]"))
