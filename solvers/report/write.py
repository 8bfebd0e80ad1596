"""write_report: a store's tables, CSVs, Markdown, figures and run totals, into its directory."""
from __future__ import annotations

from ..ensemble.store import atomic_write

from pathlib import Path

import numpy as np
import pandas as pd

from ..ensemble.store_settings import refuse_mixed_settings
from ..mobility.models import POINT_SIZE
from ..mobility.precision import Sums
from ..validation import InputError
from .figures import report_figures
from .markdown import markdown_table as _markdown
from .markdown import (SIGMA_CAVEAT, headline_markdown, headline_markers, protocol_differences, readme_markers,
                       seed_coverage, summary_markdown, update_blocks)
from .beyond import comparison_tables
from .tables import broken_then_failed, fits, sensitivity, table3, table4
from ..provenance import markdown_footer, write_json
from .comparison import migration_all_particles


def _left_out_note(df: pd.DataFrame) -> list[str]:
    lines = broken_then_failed(df)
    if not lines:
        return []
    return [f"Left out of Table IV although the detector saw them break ({len(lines)}; counted as failed in "
            "Table III, column broken_then_failed here):", "", *[f"- {x}" for x in lines], ""]


def write_report(store, out_dir: Path, command: str, readme: Path | None = None) -> dict:
    """Write table3/table4/fits as CSV and Markdown, and the figures, into out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    df = store.frame()
    if df.empty:
        raise InputError(f"the store at {store.root} holds no finished drops")
    if "t_final" not in df or df["t_final"].isna().all():  # only drops that raised in our code: no outcome yet
        first = df["message"].dropna().astype(str).iloc[0] if "message" in df and df["message"].notna().any() else ""
        raise InputError(f"the store at {store.root} holds no finished drops, only {len(df)} error record(s) (an "
                         f"exception in the code, rerun on resume; the first: {first[:120]!r})")
    df = df.copy()  # Store.frame() is sorted far-to-near, then by seed
    df["h_over_d"] = df["h_over_d"].astype(float)
    refuse_mixed_settings(df, store.root)
    t3, t4 = table3(df), table4(df)
    ft = fits(df, t4)
    sens = sensitivity(df)
    extra = comparison_tables(df, t4, t3)
    extra["migration_all"] = migration_all_particles(df, store)
    settings = df.iloc[0][["n_particles", "method", "rtol", "atol", "dt", "t_max"]].to_dict()
    precision = df.iloc[0].get("precision")  # absent (NaN) in float64 records
    settings["precision"] = precision if isinstance(precision, str) else "float64"
    settings["sensitivity"] = bool(df.iloc[0].get("sensitivity", False))
    # the wall sum's order: recorded by wall drops of the reciprocal sums only (free space has one order), and
    # one per store (refuse_mixed_settings)
    orders = df["sums"].dropna().unique() if "sums" in df else []
    settings["sums"] = str(orders[0]) if len(orders) else Sums.ORDERED.value
    # the model and the start, as the off-protocol check and every header read them (absent: the paper's)
    size, exclusion = df.iloc[0].get("size"), df.iloc[0].get("exclusion")
    settings["size"] = size if isinstance(size, str) else POINT_SIZE
    settings["exclusion"] = float(exclusion) if pd.notna(exclusion) else 0.0
    footer = markdown_footer(command)
    for name, table in (("table3", t3), ("table4", t4), ("fits", ft), ("sensitivity", sens), *extra.items()):
        if not table.empty:
            atomic_write(out_dir / f"{name}.csv", lambda tmp, t=table: t.to_csv(tmp, index=False))
    coverage = seed_coverage(df)
    # the wall model is per h/D (free space has none): name the ones the wall rows ran
    walls = df[np.isfinite(df["h_over_d"])]
    models = sorted(set(walls["model"].fillna("blake"))) if "model" in walls and len(walls) else ["blake"]
    head = {**settings, "model": ", ".join(models)}
    differs = protocol_differences(head)
    missing = store.quarantined()
    missing_note = (f"**{len(missing)} record(s) could not be read and were moved to `{store.corrupt}`; their "
                    f"drops are missing from these tables: {', '.join(m[:-5] for m in missing)}. Run the same "
                    "`tables` command again to recompute them.**" if missing else "")
    md = ["# Tables III and IV from the store", "",
          f"Store: `{store.root}`; {len(df)} drops; settings (every drop): {settings}.", "",
          coverage, "",
          *([f"Not the paper's protocol ({'; '.join(differs)}): every *_diff_sigma column is a contrast with the "
             f"paper's numbers at its own settings ({SIGMA_CAVEAT}), not a test of agreement.", ""] if differs else []),
          *([missing_note, ""] if missing else []),
          "## Table III: outcome counts (paper's values in the *_paper columns)", "", _markdown(t3), "",
          "## Table IV: (L - V0 T)/D and T/tau over broken drops", "",
          "T/tau is exp(mean ln T/tau); diff_sigma is (ours - paper) / combined error.", "",
          _markdown(t4[["h_over_d", "n_broke", "length", "length_err", "length_paper", "length_err_paper",
                        "length_diff_sigma", "time", "time_err", "time_paper", "time_err_paper",
                        "time_diff_sigma", "h_at_T", "h_at_T_err", "in_paper"]]), "",
          "h_at_T: the body centroid's mean distance from the wall at T, in D (h_over_d is where it started); "
          "rows with in_paper False are not in the paper's Table IV.", "",
          *_left_out_note(df),
          "## Fits", "", _markdown(ft) if not ft.empty else "(too few broken drops)\n"]
    for name, title, note in EXTRA_SECTIONS:
        if name in extra and not extra[name].empty:
            md += [f"## {title}", "", note, "", _markdown(extra[name])]
    if not sens.empty:
        md += ["## Detector sensitivity: Table IV with one parameter moved", "",
               "Shift in units of the main detector's error for that row; n_broke counts drops the variant "
               "confirmed within 60 tau of the main detector's confirmation.", "",
               _markdown(sens[["variant", "h_over_d", "n_broke", "n_broke_main", "length", "length_shift_sigma",
                               "time", "time_shift_sigma"]])]
    md.append(footer)
    atomic_write(out_dir / "tables.md", lambda tmp: tmp.write_text("\n".join(md)))
    wall = float(df["wall_seconds"].sum())
    # each drop's end: its finished_unix, or its record file's time for stores written before that field
    mtime = store.record_times()
    ends = [float(r["finished_unix"]) if "finished_unix" in r and pd.notna(r["finished_unix"]) else mtime[r["key"]]
            for _, r in df.iterrows()]
    starts = [e - float(w) for e, w in zip(ends, df["wall_seconds"])]
    elapsed = (max(ends) - min(starts)) if ends else None
    nfev = int(pd.to_numeric(df["nfev"], errors="coerce").fillna(0).sum()) if "nfev" in df else None
    npz = store.snapshot_file_sizes()
    write_json(out_dir / "report.json", {"drops": len(df), "drop_wall_seconds_sum": wall,
                                         "elapsed_seconds_first_start_to_last_end": elapsed,
                                         "nfev_sum": nfev,
                                         "drops_with_snapshots": len(npz),
                                         "records_unreadable": len(missing),
                                         "snapshot_kib_per_drop": (sum(npz) / len(npz) / 1024) if npz else None,
                                         "note": "elapsed: first drop start to last drop end; meaningful for "
                                                 "a store filled by one uninterrupted run",
                                         "settings": {k: (None if isinstance(v, float) and np.isnan(v) else v)
                                                      for k, v in head.items()},
                                         "not_the_papers_protocol": differs}, command)
    summary = summary_markdown(t3, t4, ft, str(out_dir), extra, coverage, head) + "\n" + (missing_note + "\n\n" if missing else "") \
        + footer
    atomic_write(out_dir / "summary.md", lambda tmp: tmp.write_text(summary))
    if readme is not None:  # the whole block (docs/paper.md) and the headline (README.md), where the file has them
        update_blocks(readme, [(summary, *readme_markers(out_dir)),
                               (headline_markdown(t4, str(out_dir), head, coverage), *headline_markers(out_dir))])
    report_figures(df, t4, sens, extra, out_dir, command)
    return {"table3": t3, "table4": t4, "fits": ft, "sensitivity": sens, **extra, "missing": missing}


EXTRA_SECTIONS = (
    ("claims", "The paper's claims about the dependence on h, tested",
     "Each claim with its test and verdict at the 5 % level ('cannot tell': the test has no power here); "
     "the tables below give the numbers behind each."),
    ("linearity", "(L - V0 T)/D, T and ln T against D/h for h >= D: line and quadratic",
     "Weighted by the rows' SEMs; h = inf at D/h = 0."),
    ("lntime_vs_length", "ln T against L per h/D", "slope_pull: (slope - weighted mean slope) / its error."),
    ("spread", "Spread of L and ln T per h/D", "SD over broken drops, with its standard error."),
    ("skewness", "Skewness of T and ln T per h/D", "D'Agostino's normality test p-values beside."),
    ("breakup_probability", "Fraction broken by T_k per h/D", "Wilson 95 % interval; failed drops left out."),
    ("retained", "Particles retained at T per h/D, and at fixed ln T",
     "Last row: least squares retained/N = a + b ln T + c D/h over all broken drops; the value is c."),
    ("block_spread", "How far blocks of 30 drops sit from the whole ensemble",
     "Per h/D over the complete blocks of 30 seeds (the paper's ensemble size): the SD of the block means "
     "against the blocks' median SEM; each block's rows are in blocks.csv.  *_perm_p: the chance that random "
     "regroupings of the same drops into blocks of the same sizes scatter as much (the seeds are exchangeable, so "
     "a small value flags a store that is not one ensemble, or a rare draw; with 12 rows and 2 quantities about one "
     "p below 0.05 is expected by chance)."),
    ("row_independence", "Does the starting cloud carry over from one h/D to the next?",
     "Every seed starts the same cloud at every h/D.  Spearman rho of min(T, T_k) over the seeds two neighbouring "
     "rows share: near zero, chaos has erased the start by break-up and the rows are independent samples."),
    ("paper_among_blocks", "Where the paper's rows fall among our blocks of 30",
     "How many of our 30-seed blocks lie below the paper's row.  Were the paper's drops one more block of the same "
     "ensemble, the count would be uniform on 0..blocks at each row; the last row is the z of the total over the "
     "rows against that (negative: the paper's rows sit low among our blocks)."),
    ("censoring", "T with the censoring and the failures taken into account",
     "The means of Table IV are over broken drops only: a drop unbroken by T_k (censored there) or failed first "
     "does not count. km_median_T: the Kaplan-Meier median with its 95 % interval; rmst_T_k: the restricted "
     "mean lifetime up to T_k (the area under the survival curve), both with failed drops censored where "
     "they stopped; *_aalen_johansen: the probability of breaking (or failing) by T_k with the other end "
     "competing; the last two columns: the geometric mean T of Table IV, and with the drops that broke and "
     "then failed counted (the failures' effect on the row)."),
    ("migration_all", "Migration: the body's centroid beside the centroid of every particle, at T",
     "Drops that stored their positions at T (seeds below the store's snapshot count). body_minus_all: how much "
     "farther from the wall the body's centroid is than all particles'; share_of_body_drift_from_selection: that "
     "difference over the body's drift from its start, the part of the migration due to which particles count "
     "as body."),
    ("agreement", "Agreement with the paper in two error conventions",
     "'as printed': the paper's errors as they stand.  'consistent with our spread': the paper's error on L "
     "replaced by SD_ours(L)/sqrt(n_paper), the SEM its row would have with our spread (the printed L errors "
     "are about twice that, which cannot be an SEM given how closely ln T follows L).  T errors as printed in both."),
    ("breakup_counts", "Table III per h/D: broken by T_k against the paper",
     "Fisher's exact test on broken / not broken (failed drops left out); with 11 rows, about one in twenty "
     "tests falls below 0.05 by chance."),
    ("lean", "The lean: ours against the paper pooled over its rows, per detector",
     "time_ratio = exp(weighted mean of ln T_ours - ln T_paper); length_shift in D; sigma from the combined "
     "errors as printed.  gap_0 is the rule without the gap; the other rows are the sensitivity variants."),
    ("fragments", "Break-ups into three or more fragments",
     "Fisher's exact test against the paper's count; third_over_threshold is the third fragment's size over "
     "the fragment-size threshold (a third fragment just above it is a small lump, not a third lobe)."),
    ("orientation", "Orientation of the fragments' centre line against the wall",
     "along_wall: angle <= 30 deg between the centre line's horizontal projection and the wall; a random "
     "orientation gives 1/3.  Wilson 95 % interval; two-sided binomial test against 1/3.  The experiment row is "
     "the paper's 23 of 25 drops at h = 2 mm."),
    ("orientation_trends", "Does the orientation follow the distance from the wall?",
     "Spearman rank correlation of the angle with D/h at the start, and with D/h at T (the body centroid's "
     "distance when it breaks), over broken wall drops."),
    ("migration", "Migration away from the wall before break-up",
     "h_at_T: the body centroid's distance from the wall at T, in D; drift = h_at_T - h/D at the start."),
)
