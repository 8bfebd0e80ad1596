"""The paper-comparison page (docs/paper.md), rendered whole from the two stores' report tables (issue 44).

The page holds each store's generated block (its report's summary.md, between the markers `report --readme`
writes) and the prose that reads them.  Every number in that prose is a field filled here from the tables the
same reports wrote beside summary.md, and every verdict word comes from the tables' own verdict columns
(claims.csv) or from a rule declared below, before it was first rendered.  The template is page.md beside this
module; report.templates renders it as it renders the study pages.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..paths import REPOSITORY as ROOT
from .markdown import readme_markers
from .templates import render

PAGE_FILE = Path("docs") / "paper.md"
REFERENCE = "results/ensemble_300"  # 300 drops per row: where the paper's claims are tested
LIKE_FOR_LIKE = "results/protocol_mixed"  # the paper's ensemble size, rerun

# The rules the prose's words follow (declared with the template, before its first render):
NEAR_SIGMA = 2.0  # a row "lies within two combined errors" of the paper's: |diff| / combined error <= this
POOLED_Z = 2.0  # a pooled shift over the rows is "significant" beyond this many standard errors
ALPHA = 0.05  # a block-scatter or trend test "flags" a row below this p
MIXED_CELL = "ode113_rtol1e-3_mixed"  # the protocol's precision at the paper's tolerance (the study's cell)


def _rows(path: Path) -> list[dict]:
    import pandas as pd  # deferred: only the docs command renders the page

    return pd.read_csv(path).to_dict("records")


def _block(root: Path, store: str) -> str:
    """The store's generated block exactly as `report --readme` splices it into the page."""
    begin, end = readme_markers(store)
    return begin + "\n" + (root / store / "summary.md").read_text() + "\n" + end


def _claims(root: Path, store: str) -> dict:
    """claims.csv by a short name: the claim's own words are long, the template names them by these."""
    names = {"(L - V0 T)/D linear": "length_linear", "ln T/tau (Table IV": "lntime_linear",
             "ln T vs L: one slope for": "one_slope_far", "ln T vs L: one slope at": "one_slope",
             "SD of L wider": "sd_length", "CV of L": "cv_length", "SD of T wider": "sd_time",
             "SD of ln T wider": "sd_lntime", "ln T more symmetric": "symmetric", "break-up hazard": "hazard",
             "more particles lost near the wall, at fixed": "lost_fixed", "more particles lost near the wall, raw":
             "lost_raw", "fragment orientation depends": "orientation", "along the wall at h/D": "experiments",
             "drops migrate away": "migration"}
    out = {}
    for r in _rows(root / store / "claims.csv"):
        for start, name in names.items():
            if str(r["claim"]).startswith(start):
                out[name] = r
    missing = set(names.values()) - set(out)
    if missing:
        raise KeyError(f"{store}/claims.csv lacks the claims {sorted(missing)}")
    return out


def _paper_rows(root: Path, store: str) -> list[dict]:
    return [r for r in _rows(root / store / "table4.csv") if r["in_paper"]]


def _within(rows: list[dict], column: str) -> int:
    return sum(abs(r[column]) <= NEAR_SIGMA for r in rows)


def _main(rows: list[dict]) -> dict:
    return next(r for r in rows if r["detector"] == "main")


def answer(t4: list[dict], lean: dict, seeds: int) -> str:
    """The comparison's answer in one sentence (table4.csv and lean.csv's main row of the reference): the
    README's line (docs_pages.study_answers) and the top of the page, decided once, here."""
    rows = [r for r in t4 if r["in_paper"]]
    z = [lean["ln_time_shift_sigma"], lean["length_shift_sigma"]]
    word = "significant" if any(abs(v) > POOLED_Z for v in z) else "not significant"
    return (f"of the paper's {len(rows)} Table IV rows, {_within(rows, 'length_diff_sigma')} in L and "
            f"{_within(rows, 'time_diff_sigma')} in T lie within {NEAR_SIGMA:g} combined errors of our {seeds}-drop "
            f"reference (`table4.csv`); pooled over them, ln T is shifted {z[0]:+.2f} σ and L {z[1]:+.2f} σ, "
            f"{word} at {POOLED_Z:g} σ (`lean.csv`).")


def reference_answer(root: Path = ROOT) -> str:
    """answer() from the reference's committed tables."""
    root = Path(root)
    report = json.loads((root / REFERENCE / "report.json").read_text())
    t4 = _rows(root / REFERENCE / "table4.csv")
    return answer(t4, _main(_rows(root / REFERENCE / "lean.csv")), report["drops"] // len(t4))


def page_context(root: Path = ROOT) -> dict:
    root = Path(root)
    ref, like = REFERENCE, LIKE_FOR_LIKE
    report = json.loads((root / ref / "report.json").read_text())
    like_report = json.loads((root / like / "report.json").read_text())
    t4 = _rows(root / ref / "table4.csv")
    paper_rows = _paper_rows(root, ref)
    blocks = _rows(root / ref / "paper_among_blocks.csv")
    n_blocks = int(blocks[0]["blocks"])
    spread = _rows(root / ref / "block_spread.csv")
    flagged = [r for r in spread if r["length_block_sd_perm_p"] < ALPHA or r["ln_time_block_sd_perm_p"] < ALPHA]
    err_ratio = sorted(r["length_err_paper"] / r["length_err"] for r in paper_rows)
    time_ratio = sorted(r["time_err_paper"] / r["time_err"] for r in paper_rows)
    migration = _rows(root / ref / "migration_all.csv")
    near = [r for r in migration if r["h_over_d"] <= 10]
    independence = _rows(root / ref / "row_independence.csv")
    orientation = {(r["source"], r["h_over_d"]): r for r in _rows(root / ref / "orientation.csv")}
    experiment = next(r for (s, _), r in orientation.items() if s == "experiment")
    frag_ref = {r["detector"]: r for r in _rows(root / ref / "fragments.csv")}
    frag_like = {r["detector"]: r for r in _rows(root / like / "fragments.csv")}
    agreement = {(r["convention"], r["quantity"]): r for r in _rows(root / like / "agreement.csv")}
    fits = {r["fit"]: r for r in _rows(root / like / "fits.csv")}
    counts = _rows(root / like / "breakup_counts.csv")
    return dict(
        NEAR_SIGMA=NEAR_SIGMA, POOLED_Z=POOLED_Z, ALPHA=ALPHA, answer=reference_answer(root),
        reference_block=_block(root, ref), like_block=_block(root, like),
        drops=report["drops"], rows=len(t4), seeds=report["drops"] // len(t4), paper_rows=len(paper_rows),
        settings=report["settings"], like_seeds=like_report["drops"] // len(_rows(root / like / "table4.csv")),
        length_within=_within(paper_rows, "length_diff_sigma"), time_within=_within(paper_rows, "time_diff_sigma"),
        length_err_ratio=err_ratio[len(err_ratio) // 2], time_err_ratio=time_ratio[len(time_ratio) // 2],
        lean=_main(_rows(root / ref / "lean.csv")), lean_like=_main(_rows(root / like / "lean.csv")),
        lean_like_gap0=next(r for r in _rows(root / like / "lean.csv") if r["detector"] == "gap_0"),
        n_blocks=n_blocks,
        above_all=[r["h_over_d"] for r in blocks
                   if r["blocks_below_paper_time"] == n_blocks and r["blocks_below_paper_length"] == n_blocks],
        below_all=[r["h_over_d"] for r in blocks
                   if r["blocks_below_paper_time"] == 0 and r["blocks_below_paper_length"] == 0],
        flagged=flagged, tests=2 * len(spread),
        family_chance=1.0 - (1.0 - min([min(r["length_block_sd_perm_p"], r["ln_time_block_sd_perm_p"])
                                        for r in flagged] or [1.0])) ** (2 * len(spread)),
        max_independence_rho=max(abs(r["spearman_rho"]) for r in independence),
        min_independence_p=min(r["p"] for r in independence),
        body_minus_all_lo=min(r["body_minus_all"] for r in near), body_minus_all_hi=max(r["body_minus_all"] for r in near),
        share_lo=min(r["share_of_body_drift_from_selection"] for r in near),
        share_hi=max(r["share_of_body_drift_from_selection"] for r in near),
        experiment=experiment, model_177=orientation[("simulation", 1.77)],
        frag_ref=frag_ref, frag_like=frag_like,
        claims=_claims(root, ref), claims_like=_claims(root, like),
        agreement=agreement, fit=fits["simulation_length_vs_inverse_h"],
        mixed_cell=next(r for r in _rows(root / "results" / "statistics" / "cell_verdicts.csv")
                        if r["cell"] == MIXED_CELL),
        counts_off=[r for r in counts if r["fisher_p"] < ALPHA], count_rows=len(counts),
    )


def page(root: Path = ROOT) -> str:
    return render("solvers.report", **page_context(root))
