"""Linear analysis of the robustness envelope: where the vertical loop is unstable, why, and
whether re-tuning the controller's structure reaches issue 12's target.

    python studies/linear_envelope.py [--out studies/results/linear_envelope.md] [--search]

Uses ``maglev.analysis.closed_loop`` (the sampled vertical loop exactly as the controller
implements it: estimator, disturbance observer, state feedback, integral, semi-zero-power
filter) with a true plant whose coil inductance L and resistance R differ from the
controller's model. A spectral radius above 1 is an unstable loop (per sample of Ts = 1 ms:
a radius of 1.01 grows by e^10 per second).

It writes these tables:

1. the nominal controller's radius over plant L x R, per mode;
2. which loop goes unstable: the same with the observer's coil model made equal to the
   plant's (its Phi, Gam, M from a design for the true L, R) while the state feedback keeps
   its nominal gains, the other way round, and the state feedback alone acting on the true
   states (``maglev.analysis.closed_loop_poles``, observer left out);
3. re-tuned designs (observer pole speeds ``ControllerConfig.observer_speeds``, tau, and the
   coil L, R the controller is designed with - all settings of the present structure): their
   worst radius over the target box L 0.6 .. 1.5 x R 0.7 .. 1.3 in each mode, on a grid finer
   than the search's; ``CANDIDATES`` are designs ``--search`` found (Nelder-Mead on the worst
   radius over a 5 x 3 box of L x R in all three modes, from the nominal design and others);
   ``--search``: the search itself again (minutes), its result added to the table;
4. the present observer speeds scaled uniformly (0.25 .. 3 x) by tau: the worst radius.

The observer speeds are a setting of the controller's configuration
(``maglev.config.ControllerConfig.observer_speeds``, part of the design cache's key): a
candidate's controller is made with its own.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from maglev import design as _design  # noqa: E402
from maglev.analysis import closed_loop, operating_point  # noqa: E402
from maglev.controller import MaglevController, design_law  # noqa: E402
from maglev.analysis import closed_loop_poles  # noqa: E402
from maglev.design import dof_model  # noqa: E402
from maglev.parameters import MagnetParameters  # noqa: E402

P = MagnetParameters()
MODES = {0: "gap-length", 1: "zero-power", 2: "semi-zero-power"}
#: Plant L and R factors of table 1 and 2.
L_FACTORS = (0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 1.0, 1.2, 1.5)
R_FACTORS = (0.7, 1.0, 1.3)
#: The target box of issue 12, as the search saw it, and finer, as the check sees it.
SEARCH_BOX = [(L, R) for L in (0.6, 0.75, 1.0, 1.25, 1.5) for R in (0.7, 1.0, 1.3)]
CHECK_BOX = [(L, R) for L in np.round(np.arange(0.6, 1.501, 0.05), 3) for R in (0.7, 0.85, 1.0, 1.15, 1.3)]
#: Observer parts of a DofDesign (the rest is the state feedback).
OBSERVER_FIELDS = ("Phi", "Gam", "off", "M")

#: Re-tuned designs found by ``--search`` (observer speeds, tau [s], design L and R as
#: factors of Table 1's); the script computes their radii, it does not take them on trust.
CANDIDATES = {
    "nominal": dict(speeds=_design.OBSERVER_SPEEDS, tau=0.05, L=1.0, R=1.0),
    # Nelder-Mead (260 evaluations) on zero-power mode alone from (tau 0.11, design L 0.95, speeds
    # 0.4 .. 13, the best of 160 random designs): worst 0.9942 over SEARCH_BOX; 0.997 in all three
    # modes at once (the semi-zero-power filter's own pole, exp(-2 pi fc Ts) = 0.99686 at 0.5 Hz).
    "re-tuned": dict(speeds=(0.3, 2.35, 2.51, 4.01, 5.55), tau=0.052, L=0.941, R=1.0),
    # The same search (150 evaluations, all three modes) from "re-tuned" with every speed kept
    # >= 1 (no observer pole slower than the controller's): it ended at 1.0062 over SEARCH_BOX.
    "speeds >= 1": dict(speeds=(1.0, 2.152, 2.344, 6.427, 9.642), tau=0.0693, L=1.030, R=1.0),
}


def plant(L: float = 1.0, R: float = 1.0, m: float = 1.0) -> MagnetParameters:
    """Table 1 with L, R and m scaled by these factors."""
    return dataclasses.replace(P, L=P.L * L, R=P.R * R, m=P.m * m)


class Hybrid:
    """A controller for ``closed_loop`` whose observer comes from one design and feedback from another.

    Parameters
    ----------
    observer, feedback : MaglevController
        Where the observer (``OBSERVER_FIELDS``) and the state feedback (the rest) come from.
    """

    def __init__(self, observer: MaglevController, feedback: MaglevController):
        self.obs, self.fb, self.config = observer, feedback, feedback.config

    def reset(self, gap, current):
        self.obs.reset(gap, current)
        self.fb.reset(gap, current)
        self.g_op, self.i_op = self.fb.g_op, self.fb.i_op

    @property
    def assumed_delay(self) -> int:
        """The delay the feedback design assumes (``MaglevController.assumed_delay``)."""
        return self.fb.assumed_delay

    def designs(self, mode):
        do, df = self.obs.designs(mode)[0], self.fb.designs(mode)[0]
        return (dataclasses.replace(df, **{k: getattr(do, k) for k in OBSERVER_FIELDS}),)


def radius(mode: int, true_plant: MagnetParameters, controller) -> float:
    """Spectral radius of the linear vertical loop [-]."""
    return closed_loop(mode, plant=true_plant, controller=controller).spectral_radius()


def state_feedback_radius(mode: int, true_plant: MagnetParameters, ctl: MaglevController) -> float:
    """Radius of ``ctl``'s state feedback and integral acting on the true plant's true states."""
    g0, i0 = operating_point(mode, true_plant)
    ctl.reset(g0, i0)
    d = ctl.designs(mode)[0]
    model = dof_model(ctl.config.params, 0, ctl.g_op, ctl.i_op)
    poles = closed_loop_poles(model, d, ctl.config.Ts, design_law(mode), plant=dof_model(true_plant, 0, g0, i0))
    return float(np.max(np.abs(poles)))


def nominal_table() -> list:
    lines = ["| mode, plant R | " + " | ".join(f"L {x:g}" for x in L_FACTORS) + " |",
             "|---" * (1 + len(L_FACTORS)) + "|"]
    ctl = MaglevController(P)
    for mode in MODES:
        for R in R_FACTORS:
            r = [radius(mode, plant(L, R), ctl) for L in L_FACTORS]
            lines.append(f"| {mode} {MODES[mode]}, R {R:g} | " + " | ".join(_cell(x) for x in r) + " |")
    return lines


def attribution_table(R_list=(1.0, 0.7, 1.3)) -> list:
    Ls = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5)
    lines = ["| mode, plant R | loop | " + " | ".join(f"L {x:g}" for x in Ls) + " |",
             "|---" * (2 + len(Ls)) + "|"]
    nom = MaglevController(P)
    for mode in MODES:
        for R in R_list:
            rows = {"nominal (observer and feedback designed for Table 1)": [],
                    "observer designed for the plant's L, R; feedback nominal": [],
                    "observer nominal; feedback designed for the plant's L, R": [],
                    "state feedback alone on the true states (no observer)": []}
            for L in Ls:
                pl = plant(L, R)
                true = MaglevController(pl)
                vals = (radius(mode, pl, nom), radius(mode, pl, Hybrid(true, nom)),
                        radius(mode, pl, Hybrid(nom, true)), state_feedback_radius(mode, pl, nom))
                for k, v in zip(rows, vals):
                    rows[k].append(v)
            for k, v in rows.items():
                lines.append(f"| {mode}, R {R:g} | {k} | " + " | ".join(_cell(x) for x in v) + " |")
    return lines


def worst(c: dict, box, modes=tuple(MODES)) -> dict:
    """Mode -> (worst radius, (L, R) where) of design ``c`` over ``box``; 'nominal': its radius at Table 1."""
    out = {}
    ctl = MaglevController(plant(c["L"], c["R"]), tau=c["tau"],
                           observer_speeds=tuple(float(s) for s in c["speeds"]))
    for mode in modes:
        r = [(radius(mode, plant(L, R), ctl), (L, R)) for L, R in box]
        out[mode] = max(r)
    out["nominal"] = max(radius(mode, P, ctl) for mode in modes)
    out["m 1.5"] = max(radius(mode, plant(m=1.5), ctl) for mode in modes)
    return out


def candidates_table(cands: dict) -> list:
    lines = ["| design | observer speeds | tau [s] | design L, R / Table 1 | " +
             " | ".join(f"worst, mode {m}" for m in MODES) + " | at Table 1 | m 1.5 |",
             "|---" * (6 + len(MODES)) + "|"]
    for name, c in cands.items():
        w = worst(c, CHECK_BOX)
        cells = [f"{_cell(w[m][0])} (L {w[m][1][0]:g}, R {w[m][1][1]:g})" for m in MODES]
        lines.append(f"| {name} | {', '.join(f'{s:.3g}' for s in c['speeds'])} | {c['tau']:.3g} | "
                     f"{c['L']:.3g}, {c['R']:.3g} | " + " | ".join(cells) +
                     f" | {_cell(w['nominal'])} | {_cell(w['m 1.5'])} |")
    return lines


#: Uniform scalings of the present observer speeds, and the tau values, of ``scaling_table``.
SCALES = (0.25, 0.5, 1.0, 2.0, 3.0)
TAUS = (0.03, 0.05, 0.08, 0.12, 0.2)


def scaling_table() -> list:
    """Worst radius over SEARCH_BOX (all modes) of the present speeds scaled uniformly, by tau."""
    lines = ["| speeds x \\ tau [s] | " + " | ".join(f"{t:g}" for t in TAUS) + " |",
             "|---" * (1 + len(TAUS)) + "|"]
    for k in SCALES:
        cells = []
        for tau in TAUS:
            c = dict(speeds=tuple(k * x for x in CANDIDATES["nominal"]["speeds"]), tau=tau, L=1.0, R=1.0)
            w = worst(c, SEARCH_BOX)
            cells.append(_cell(max(w[m][0] for m in MODES)))
        lines.append(f"| {k:g} | " + " | ".join(cells) + " |")
    return lines


def search(x0s, maxfev=200) -> dict:
    """Nelder-Mead on log(speeds), log(tau), log(L), log(R) of the worst radius over SEARCH_BOX."""
    from scipy.optimize import minimize

    def unpack(x):
        return dict(speeds=tuple(np.sort(np.exp(x[:5]))), tau=float(np.exp(x[5])),
                    L=float(np.exp(x[6])), R=float(np.exp(x[7])))

    def cost(x):
        c = unpack(x)
        if not (0.025 <= c["tau"] <= 0.4 and 0.1 < min(c["speeds"]) and max(c["speeds"]) < 40
                and 0.5 < c["L"] < 2 and 0.5 < c["R"] < 2):
            return 10.0
        try:
            return max(v[0] for k, v in worst(c, SEARCH_BOX).items() if k in MODES)
        except (ValueError, np.linalg.LinAlgError):
            return 10.0
    best = None
    for x0 in x0s:
        r = minimize(cost, x0, method="Nelder-Mead", options=dict(maxfev=maxfev, xatol=1e-3, fatol=1e-5))
        print(f"search from {np.round(np.exp(x0), 3)}: worst radius {r.fun:.4f}", file=sys.stderr)
        if best is None or r.fun < best.fun:
            best = r
    return unpack(best.x)


def _cell(x: float) -> str:
    return f"**{x:.3f}**" if x >= 1.0 else f"{x:.3f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "studies" / "results" / "linear_envelope.md")
    ap.add_argument("--search", action="store_true", help="run the re-tuning search again (minutes)")
    args = ap.parse_args(argv)
    cands = dict(CANDIDATES)
    if args.search:
        starts = [np.r_[np.log(c["speeds"]), np.log(c["tau"]), np.log(c["L"]), np.log(c["R"])]
                  for c in cands.values()]
        cands["found now"] = search(starts)
    md = ["# Linear analysis of the robustness envelope", "",
          "Generated by `python studies/linear_envelope.py` (see its docstring). Spectral radius of the "
          "sampled vertical closed loop (Ts = 1 ms) of `maglev.analysis.closed_loop` with a plant whose "
          "L and R are the given factors of Table 1's; **bold**: unstable (>= 1).", "",
          "## 1. The nominal controller", ""] + nominal_table() + [
          "", "## 2. Which loop goes unstable", "",
          "The observer's model of the coil (its Phi, Gam and gain M) against the state feedback's gains: "
          "each designed for Table 1 (nominal) or for the plant's true L and R.", ""] + attribution_table() + [
          "", "## 3. Re-tuned designs of the same structure", "",
          f"Worst radius over L 0.6 .. 1.5 (step 0.05) x R 0.7 .. 1.3 (step 0.15) of Table 1's, where it "
          f"is; 'at Table 1': the worst over the modes for the nominal plant; 'm 1.5': for 1.5 times "
          f"the mass.", ""] + candidates_table(cands) + [
          "", "## 4. The present observer speeds scaled uniformly", "",
          "Worst radius over the search's box (L 0.6, 0.75, 1, 1.25, 1.5 x R 0.7, 1, 1.3) in all three "
          "modes, the observer speeds (4, 4.5, 5, 5.5, 6) times a factor, by tau; design L, R = Table 1's. "
          "At tau 0.03 .. 0.08 s a faster observer makes the mismatched loop worse; no uniform scaling "
          "is stable over the box.",
          ""] + scaling_table() + [""]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(md) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
