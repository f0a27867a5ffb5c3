"""The plain-text summary of an :class:`Estimate`: method, data, diagnostics, the parameters.

What ``ident identify`` prints and the report's ``summary.txt``; no plotting library, so the
command imports matplotlib only for ``--report``.
"""

from __future__ import annotations

from ident.estimation.estimate import Estimate
from ident.estimation.lstsq import WEAK_SHOWN


def _rows_text(options) -> str:
    """How the rows were formed, in words."""
    if options.get("static_threshold") is not None:
        return f"static samples (every |dq| < {options['static_threshold']:g} rad/s)"
    return f"{options.get('form')} ({options.get('filter') or 'accelerations'})"


def _used_text(data: dict) -> str:
    """``N samples read, M rows used`` (older estimates: ``M of N samples used``)."""
    if "n_read" not in data:
        return f"{data.get('n_samples_used', '?')} of {data.get('n_samples', '?')} samples used"
    return f"{data['n_read']} samples read, {data.get('n_samples_used', 0)} used"


def samples_text(data: dict) -> str:
    """What became of the samples read (the counts of
    :class:`~ident.identification.segments.SegmentCounts` in ``estimate.data``): segments,
    resampled, too short, trimmed, used; every count adds up to the samples read."""
    used = int(data.get("n_samples_used", 0))
    parts = [f"{data['n_read']} read in {data['n_segments']} segment(s)"]
    if data.get("n_resampled_segments"):
        parts.append(
            f"{data['n_resampled_segments']} segment(s) with irregular stamps resampled onto a "
            f"uniform {data.get('dt_s', float('nan')):.3g} s grid (their "
            f"{data['n_resampled_read']} samples, {data['n_stale']} stale rows dropped first, "
            f"became {data['n_resampled']})"
        )
    if data.get("n_short_segments"):
        parts.append(
            f"{data['n_short_samples']} in {data['n_short_segments']} segment(s) too short for a "
            "row after the trim: dropped"
        )
    kept = data["n_read"] - data["n_short_samples"] - data["n_resampled_read"] + data["n_resampled"]
    if data.get("n_trimmed"):
        share = 100.0 * data["n_trimmed"] / max(kept, 1)
        parts.append(
            f"{data['n_trimmed']} trimmed at the segment starts (up to {data['trim_s']:.3g} s "
            f"each, {share:.0f} % of the samples kept; --trim)"
        )
    if kept - data.get("n_trimmed", 0) > used:
        parts.append(f"{kept - data.get('n_trimmed', 0) - used} not static: left out")
    parts.append(f"{used} used")
    return "; ".join(parts)


SELECTION_SHOWN = 5
"""Candidates of the cross-validation shown in the summary (the best, and the default)."""


def selection_lines(
    record: dict | None, uncertainty: dict | None = None, shown: int = SELECTION_SHOWN
) -> list[str]:
    """The cross-validation's choice and its best candidates (``diagnostics["selection"]``),
    and where the std comes from (``diagnostics["uncertainty"]``).

    Every candidate's scores are in the estimate; the summary shows the ``shown`` best and the
    default (the first candidate), with their held-out NRMSE per row group.
    """
    lines = []
    if record and len(record["candidates"]) > 1:
        lines.extend(_selection_table(record, shown))
    if uncertainty:
        ratio = uncertainty["variance_ratio_median"]
        if uncertainty["residuals_correlated"]:
            lines.append(
                f"std: block jackknife over {uncertainty['blocks']} time blocks (the residuals "
                f"are correlated in time: its variances are {ratio:.3g}x the textbook ones, "
                f"median; threshold {uncertainty['threshold']:.3g})"
            )
        else:
            lines.append(
                f"std: textbook (the block jackknife's variances are {ratio:.3g}x its own, "
                f"median, below {uncertainty['threshold']:.3g}: no correlation in time shown)"
            )
    return lines


def _selection_table(record: dict, shown: int) -> list[str]:
    candidates = record["candidates"]
    chosen = record["chosen"]
    label = candidates[chosen]["label"]
    why = "the default" if chosen == 0 else "over the default"
    lines = [
        f"model selected by {record['folds']}-fold cross-validation over contiguous time blocks "
        f"({len(candidates)} candidates, held-out NRMSE judged in {record['judged_by']}): "
        f"{label} ({why}; --select none: the options as given)",
        f"  {'mean %':>7}  {'per group %':<{8 * len(record['groups'])}}  candidate",
    ]
    ranked = sorted(range(len(candidates)), key=lambda i: candidates[i]["mean_percent"])
    keep = ranked[:shown] + [i for i in (0, chosen) if i not in ranked[:shown]]
    for i in keep:
        c = candidates[i]
        per = " ".join(f"{v:7.3g}" for v in c["nrmse_percent"])
        mark = "*" if i == chosen else " "
        tag = " (default)" if i == 0 else ""
        lines.append(f"{mark} {c['mean_percent']:7.3g}  {per}  {c['label']}{tag}")
    return lines


def summary_text(estimate: Estimate, validation: dict | None = None) -> str:
    """A short plain-text summary: method, data, diagnostics, table of estimates."""
    d = estimate.diagnostics
    data = estimate.data
    lines = [
        f"ident identification of {estimate.robot_name} ({estimate.robot}), model "
        f"{estimate.model}, method {estimate.method}",
        f"data: {data.get('n_logs', '?')} log(s), {_used_text(data)}, "
        f"{data.get('duration_s', float('nan')):.3g} s at dt = "
        f"{data.get('dt_s', float('nan')):.3g} s; rows: {_rows_text(estimate.options)}",
    ]
    if "n_read" in data:
        lines.append(f"samples: {samples_text(data)}")
    lines.extend(selection_lines(d.get("selection"), d.get("uncertainty")))
    if "rank" in d:
        lines.append(
            f"rank {d['rank']} of {len(estimate.names)} unknown(s); condition number "
            f"{d.get('condition_number', float('nan')):.3g} (column-scaled "
            f"{d.get('scaled_condition_number', float('nan')):.3g})"
        )
    if "status" in d:
        lines.append(f"solver {d.get('solver')}: {d.get('status')}")
    groups = data.get("groups", [])
    if "residual_rms" in d:
        rms = ", ".join(f"{g} {v:.3g}" for g, v in zip(groups, d["residual_rms"], strict=False))
        lines.append(f"residual RMS per axis: {rms}")
    weak = d.get("weak_directions", [])
    lines.extend(f"weakly excited: {w}" for w in weak[:WEAK_SHOWN])
    if len(weak) > WEAK_SHOWN:
        lines.append(f"... and {len(weak) - WEAK_SHOWN} more weakly excited directions")
    if validation:
        val = ", ".join(
            f"{g} {v:.3g} ({r:.2f} %)"
            for g, v, r in zip(
                validation["groups"],
                validation["rms"],
                validation["relative_rms_percent"],
                strict=False,
            )
        )
        lines.append(f"validation prediction RMS: {val}")
    lines.append("")
    has_true = estimate.true_values is not None
    header = f"{'name':<9} {'value':>14} {'std':>11} {'rel.std%':>9}"
    header += f" {'true':>14}" if has_true else ""
    lines.append(header + "  expression")
    for row in estimate.table():
        line = (
            f"{row['name']:<9} {row['value']:>14.8g} {row['std']:>11.3g} "
            f"{row['relative_std_percent']:>9.3g}"
        )
        if has_true:
            line += f" {row.get('true', float('nan')):>14.8g}"
        lines.append(line + "  " + row["expression"])
    std = estimate.standard_by_link()
    if std:
        lines.append("")
        lines.append("standard parameters per link (physically consistent):")
        for link, params in std.items():
            lines.append(f"  {link}: " + ", ".join(f"{k}={v:.6g}" for k, v in params.items()))
    return "\n".join(lines) + "\n"
