"""The finite-size page's prose fields (page.md): the balanced design's effects in words, by the rule its table
already carries, and every number the prose quotes, from the tables the report computed in the same call."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from ...mobility import radius_for
from ...protocol import PAPER_N
from ...report.censored import NOT_DETECTABLY
from ...report.equivalence import DECIDE_CAP, drops_at


# The page's word rules (page.md), declared with the template before it was first rendered on the data
WORDS = {("ln RMST T", "positive"): "lengthens T", ("ln RMST T", "negative"): "shortens T",
         ("L index - 1/2", "positive"): "lengthens L", ("L index - 1/2", "negative"): "shortens L"}
FISHER_ALPHA = 0.05  # a cell "differs from the experiments" in drops left unbroken where Fisher's p is below


def _word(effect: str, quantity: str, direction: str) -> str:
    """The rule's direction in the quantity's words; an interaction has a sign, not a verb."""
    short = "T" if quantity.endswith("T") else "L"
    if direction not in ("positive", "negative"):
        return f"moves {short} not detectably" if effect != "interaction" else f"not detectable in {short}"
    return f"{direction} in {short}" if effect == "interaction" else WORDS[(quantity, direction)]


def _effect_words(effects: pd.DataFrame) -> list[dict]:
    """Per N: per effect, per quantity, its word (the declared rule's direction, in the quantity's words) and
    interval at each distance."""
    out = []
    for n, at_n in effects.groupby("n_particles", sort=True):
        by_effect = []
        for effect, e in at_n.groupby("effect", sort=False):
            parts = []
            for q, eq_ in e.groupby("quantity", sort=False):
                parts.append({"quantity": q, "at": [{
                    "h": r["h_over_d"], "word": _word(effect, q, r["direction"]),
                    "value": r["value"], "lo": r["lo95"], "hi": r["hi95"]} for _, r in eq_.iterrows()]})
            by_effect.append({"effect": effect, "parts": parts})
        out.append({"n": int(n), "drops": int(at_n["drops"].min()), "effects": by_effect})
    return out


def page_context(table: pd.DataFrame, shifts: pd.DataFrame, balanced_tables: tuple | None, root: Path) -> dict:
    """The fields of the page's prose: every number and word from the tables the report computed in this call
    (models, shifts, the balanced design's) and the kernel-cost measurement committed beside them."""
    spheres = table[table["model"] != "point forces"]
    radius = {r["phase"]: r["radius_over_D"] for _, r in spheres.drop_duplicates("phase").iterrows()}
    overlap = {r["phase"]: 100 * r["overlapping_at_start"] for _, r in spheres.drop_duplicates("phase").iterrows()}
    cells_t, effects, starts, pairing = balanced_tables if balanced_tables is not None else (None,) * 4
    unbroken, fisher = [], []
    if cells_t is not None:
        for _, r in cells_t.iterrows():
            unbroken.append({"n": int(r["n_particles"]), "h": r["h_over_d"], "start": r["start"], "model": r["model"],
                             "unbroken": int(r["unbroken"]), "drops": int(r["drops"]),
                             "differs": bool(r["fisher_p_unbroken_vs_experiment"] < FISHER_ALPHA),
                             "p": r["fisher_p_unbroken_vs_experiment"]})
    cost_path = Path(root) / "kernel_cost.json"
    ratios = [r["ratio"] for r in json.loads(cost_path.read_text())["rows"]] if cost_path.exists() else []
    ln_t = shifts[shifts["quantity"] == "ln T"].set_index(["phase", "h_over_d"])["shift"]
    ratio_II_I = {h: ln_t.get(("II_N700", h), float("nan")) / ln_t.get(("I_N700", h), float("nan"))
                  for h in shifts["h_over_d"].unique() if ("I_N700", h) in ln_t.index}
    tost = [{"phase": r["phase"], "h": r["h_over_d"], "L": bool(r["L_equivalent"]), "T": bool(r["T_equivalent"])}
            for _, r in spheres.iterrows()]
    rho = {int(n): (g["rho_L"].abs().max(), g["rho_lnT"].abs().max()) for n, g in
           spheres[spheres["start"] == "uniform"].groupby("n_particles")}
    pair_rho = ({int(n): g[["rho_min_T_Tk", "rho_L_lab_ranked"]].abs().max().max() for n, g in
                 pairing.groupby("n_particles")} if pairing is not None else {})
    crossings = {(r["phase"], r["model"], r["h_over_d"]): int(r["wall_crossings"]) for _, r in table.iterrows()}
    return {"radius": radius, "overlap": overlap, "rule_radius": {k: radius_for(k, PAPER_N) for k in ("I", "II")},
            "paper_n": PAPER_N, "balanced": _effect_words(effects) if effects is not None else [],
            "unbroken": unbroken, "fisher_alpha": f"{FISHER_ALPHA:g}",
            "cost_ratio": (min(ratios), max(ratios)) if ratios else None, "ratio_II_I": ratio_II_I,
            "radius_ratio": radius.get("II_N700", float("nan")) / radius.get("I_N700", float("nan")),
            "overlap_ratio": overlap.get("II_N700", float("nan")) / overlap.get("I_N700", float("nan")),
            "tost": tost, "rho": rho, "pair_rho": pair_rho,
            "crossings": sum(crossings.values()), "phases_run": sorted(table["phase"].unique())}


def _interval(r) -> str:
    return f"{r['value']:+.3f} [{r['lo95']:+.3f}, {r['hi95']:+.3f}], {r['direction']}"


def answer(effects: pd.DataFrame) -> str:
    """The study's answer in one sentence (balanced_effects.csv as the report computes it), at the largest N of
    the start x model design: the README's line (docs_pages.study_answers) and the top of the page."""
    top = effects[effects["n_particles"] == effects["n_particles"].max()]
    parts = []
    for (h, q), g in top.groupby(["h_over_d", "quantity"], sort=False):
        e = g.set_index("effect")
        parts.append(f"h/D {h}, {q}: start " + _interval(e.loc["start hard vs uniform"]) + "; size "
                     + _interval(e.loc["model spheres I vs point forces"]) + "; interaction "
                     + _interval(e.loc["interaction"]))
    text = (f"the start x model design at N = {int(top['n_particles'].max())} (`balanced_effects.csv`, 95 %): "
            + " | ".join(parts) + ".")
    # what would decide an effect the interval cannot sign: the drops at which its 95 % interval would exclude
    # zero, were the measured effect and spread to stay (the interval narrows as 1/sqrt(drops))
    open_ = top[top["direction"] == NOT_DETECTABLY]
    if len(open_):
        text += (" What would sign each effect not detectably away from zero, at its measured value and spread: "
                 + "; ".join(f"h/D {r['h_over_d']}, {r['quantity']}, {r['effect']}: " + _drops_to_sign(r)
                             for _, r in open_.iterrows()) + ".")
    return text


def _drops_to_sign(r) -> str:
    half = (r["hi95"] - r["lo95"]) / 2
    if not r["value"] or half <= 0:
        return "no measured effect to extrapolate"
    need = drops_at(int(r["drops"]), (half / abs(r["value"])) ** 2)
    if math.isinf(need):
        return f"more than {DECIDE_CAP:g} times the drops"
    return f"{need} drops per cell ({r['drops']} now)"
