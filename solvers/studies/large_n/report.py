"""The model toward the experiments' particle count (issue 14): N = 1400, 2800, 7100 at h/D = inf and 1.77.

One registry of sizes, each with the seeds it is run to on a CPU (the issue's
minimums); every size is the paper's protocol otherwise (ode113 at rtol 1e-3 /
atol 1e-6, mixed precision, T_k = 3920 tau) in its own resumable store under
results/large_n/.  N = 700 is not rerun: its rows are the 300-seed ensemble's
at the same two distances.  `report` writes n_dependence.csv/.md, the power
laws, the laboratory-frame comparison with the experiments and the figure.

    python -m solvers study large-n run [--n 1400,2800] [--seeds S] [--workers 2 | --scheduler ADDR] [--backend cuda]
    python -m solvers study large-n report
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from ...ensemble.frames import cut_frame
from ...paths import shown
from ...protocol import EXPERIMENT_H, PAPER_N
from ...provenance import markdown_footer
from ...report import orientation
from ...report.equivalence import MARGIN_FAILED, failed_difference_bound, margin_words
from ...report.markdown import h_key, markdown_table
from ...report.templates import render, write_page
from ...validation import InputError
from . import n_dependence as nd
from . import page
from . import tolerance_shift
from .cells import BASE_STORE, LARGE_N_H, ROOT, SIZES


def frames(sizes, root: Path = ROOT, base: Path | None = BASE_STORE) -> dict:
    """{N: frame} at the two distances, N = 700 from the base store where it has drops."""
    paths = {s.n_particles: s.path(root) for s in sizes}
    if base is not None:
        paths = {PAPER_N: Path(base), **paths}
    out = {n: cut_frame(path, LARGE_N_H, n_particles=n) for n, path in paths.items()}
    return {n: df for n, df in out.items() if not df.empty}


def tolerance_report(sizes, root: Path, command: str = "", reference_root: Path = ROOT) -> pd.DataFrame:
    """tolerance_shift.csv/.md in root: the sizes run at another rtol (issue 31) against the paper's
    tolerance in reference_root, on the seeds both hold, against the declared margins."""
    cell, ref = frames(sizes, root, None), frames(sizes, reference_root, None)
    table = tolerance_shift.tolerance_shift(cell, ref)
    root = Path(root)
    table.to_csv(root / "tolerance_shift.csv", index=False)
    planned = {s.n_particles: s.seeds for s in sizes}
    held = ", ".join(f"N = {r['n_particles']} h/D {r['h_over_d']}: {r['seeds']} of {planned.get(r['n_particles'], '?')} "
                     "seeds" for _, r in table.iterrows())

    def verdict(r) -> str:
        # at 50 drops a side the failure margin cannot be shown even with none failed on either side: say so,
        # with the bound, rather than let the margin sized for 300-drop cells decide
        floor = failed_difference_bound(0, int(r["seeds"]), 0, int(r["seeds"]))
        lt = [w for w, ok in (("L", r["L_equivalent"]), ("T", r["T_equivalent"])) if not ok]
        words = ("L and T equivalent within the margins" if not lt else
                 f"not shown equivalent ({' and '.join(lt)} outside the margins)")
        words += (f": L {100 * r['L_shift']:+.1f} % [{100 * r['L_lo90']:+.1f}, {100 * r['L_hi90']:+.1f}], "
                  f"T {100 * r['T_shift']:+.1f} % [{100 * r['T_lo90']:+.1f}, {100 * r['T_hi90']:+.1f}]; failed "
                  f"{r['failed']} against {r['failed_reference']}")
        if not r["failures_within_margin"] and floor >= MARGIN_FAILED:
            words += (f" (the failure margin, {100 * MARGIN_FAILED:g} points, cannot be shown at {r['seeds']} drops "
                      f"a side: with none failed on either side the bound is {100 * floor:.1f} points)")
        if r["seeds"] < planned.get(r["n_particles"], 0):
            words += " (still filling: no verdict yet)"
        return f"- N = {r['n_particles']}, h/D = {r['h_over_d']}: {words}."

    verdicts = [verdict(r) for _, r in table.iterrows()]
    md = ["# The tolerance at large N: this root's rtol against the paper's (issue 31)", "",
          f"This root (`{root}`) against `{reference_root}` on the seeds both hold. Held: {held or 'nothing'}. "
          f"Margins declared in solvers/report/equivalence.py before the run: {margin_words()}. Shifts are this "
          "root minus the reference, 90 % intervals.", "", markdown_table(table) if len(table) else "(no drops)", "",
          *verdicts, "", markdown_footer(command)]
    (root / "tolerance_shift.md").write_text("\n".join(md) + "\n")
    return table


def report(sizes=SIZES, root: Path = ROOT, command: str = "", base: Path | None = BASE_STORE,
           readme: Path | None = None, write: bool = True) -> dict:
    """n_dependence.csv/.md, power_laws.csv, lab_frame.csv, meets_experiments.csv, n_dependence.png and
    survival_by_n.png in root (write False: none, for a page compared with the committed one); with readme,
    the study's page there, rewritten whole."""
    data = frames(sizes, root, base)
    if not data:
        raise InputError(f"no drops at h/D = inf or 1.77 under {root} (or {base}): run python -m solvers study large-n run")
    table = nd.n_table(data)
    laws = nd.power_laws(table)
    lab = nd.lab_frame(table)
    meet = nd.where_model_meets_experiments(table, lab)
    dip = nd.dip_table(data)
    trends = nd.variant_trends(data)
    near = h_key(float(EXPERIMENT_H))
    orient_trend = orientation.trend(table, near)
    orient_vs = orientation.against_experiment(table, data, near)
    orient_line = orientation.sentence(orient_trend, orient_vs, near)
    # a root of reruns with the variants (large-n --sensitivity) is checked against the stored drops it repeats
    rerun = {n: df for n, df in data.items()
             if n != PAPER_N and "sensitivity" in df and df["sensitivity"].fillna(False).astype(bool).any()}
    reruns = (tolerance_shift.rerun_matches(rerun, frames(sizes, ROOT, None))
              if rerun and Path(root).resolve() != ROOT.resolve() else pd.DataFrame())
    root = Path(root)
    planned_of = {s.n_particles: 2 * s.seeds for s in sizes}
    held_vs = ", ".join(f"N = {n}: {len(df)}" + (f" of {planned_of[n]} planned" if n in planned_of else "")
                        + " drops" for n, df in sorted(data.items()))
    text = page.readme_block(table, laws, lab, meet, held_vs, dip) + "\n" + orient_line
    rendered = render(__package__, block=text, begin=page.README_MARKERS[0], end=page.README_MARKERS[1],
                      answer=page.answer(meet), **page.page_context(table, laws, lab, dip))
    if not write:
        return {"table": table, "power_laws": laws, "lab_frame": lab, "meets_experiments": meet,
                "t_quantiles": dip, "page": rendered}
    root.mkdir(parents=True, exist_ok=True)
    for name, t in (("n_dependence", table), ("power_laws", laws), ("lab_frame", lab), ("meets_experiments", meet),
                    ("t_quantiles_by_n", dip), ("variant_trends", trends)):
        if t.empty and name == "variant_trends":  # only where some size ran with the variants
            continue
        t.to_csv(root / f"{name}.csv", index=False)
    pd.DataFrame([{"h_over_d": near, **{f"trend_{k}": v for k, v in orient_trend.items()}, **orient_vs}]).to_csv(
        root / "orientation_by_n.csv", index=False)
    planned = ", ".join(f"N = {s.n_particles}: {s.seeds} seeds" for s in sizes)
    t_max = ", ".join(sorted({f"{float(v):g}" for df in data.values() for v in df["t_max"]}))
    held = ", ".join(f"N = {n}: {len(df)} drops" for n, df in sorted(data.items()))
    md = ["# The drop against the particle number N (issue 14)", "",
          f"Planned per h/D: {planned}" + (f"; N = {PAPER_N} from `{shown(base)}`" if base is not None else "")
          + f". Held now: {held}. Every size: ode113 rtol 1e-3 / atol 1e-6, mixed precision, T_k = {t_max} tau. "
          "`censored`: drops not broken by T_k (their T and L are unknown, so many of them bias the means low). "
          "`time` is the arithmetic mean of T over broken drops, as the experiments' Table II is; Table IV's T is "
          "exp(mean ln T), given here as `ln_time`.", "",
          markdown_table(table), "",
          "## Power laws q = a N^b (weighted least squares on ln q; the exponent's error from the SEMs, inflated "
          "by sqrt(chi^2/dof) where the sizes scatter more; chi^2 needs three sizes)", "", markdown_table(laws), "",
          "## Laboratory frame beside the experiments (paper Table II; V0 at each N from the paper's models I and II, "
          "V0 T/D = 5/(12 N d/D) T/tau)", "",
          markdown_table(lab), "",
          "## Where the model meets the experiments (between which sizes run it passes each; the power law's "
          "crossing n_star, with n_star_lo/hi at one standard error, only where the sizes lie on a power law)",
          "", markdown_table(meet), "",
          "## Where in the distribution T moves with N (`t_quantiles_by_n.csv`)", "",
          "Kaplan-Meier time by which 10, 25, 50 and 75 % of the drops have broken (t10 ... t75, 95 % intervals), "
          "on two clocks: T, the bending onset, and the split, which the bending criterion does not set. "
          "rho_T_retained: Spearman correlation over broken drops of T with the particles the body keeps at T.", "",
          markdown_table(dip), "",
          "From the smallest size to the next: " + nd.dip_sentence(dip, *sorted(data)[:2]) + "."
          if len(data) > 1 else "", "",
          "## The orientation against N (`orientation_by_n.csv`, solvers/report/orientation.py)", "",
          orient_line.removeprefix("- "), "",
          *(["## The N dependence under each detector variant (`variant_trends.csv`)", "",
             "Per variant and step between sizes: the change of mean ln T and of mean (L - V0 T)/D over broken "
             "drops, its standard error and z; the Kaplan-Meier median of T at both ends. Only sizes whose drops "
             "ran with the variants enter a variant's rows.", "", markdown_table(trends), ""]
            if len(trends) and (trends["variant"] != nd.MAIN_DETECTOR).any() else []),
          *(["## This root's drops against the same seeds in `results/large_n`", "",
             "A rerun in the arithmetic that made the stored drops leaves the main detector's outcome as stored: "
             "per N, the drops both hold and how many are identical in every outcome field.", "",
             markdown_table(reruns), ""] if len(reruns) else []),
          markdown_footer(command)]
    (root / "n_dependence.md").write_text("\n".join(md) + "\n")
    page.figure(table, root, command, lab)
    page.survival_by_n(data, root, command)
    if readme is not None:
        write_page(readme, rendered, *page.README_MARKERS)
    return {"table": table, "power_laws": laws, "lab_frame": lab, "meets_experiments": meet, "t_quantiles": dip,
            "page": rendered}
