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


def summary_text(estimate: Estimate, validation: dict | None = None) -> str:
    """A short plain-text summary: method, data, diagnostics, table of estimates."""
    d = estimate.diagnostics
    data = estimate.data
    lines = [
        f"ident identification of {estimate.robot_name} ({estimate.robot}), model "
        f"{estimate.model}, method {estimate.method}",
        f"data: {data.get('n_logs', '?')} log(s), {data.get('n_samples_used', '?')} of "
        f"{data.get('n_samples', '?')} samples used, {data.get('duration_s', float('nan')):.3g} s "
        f"at dt = {data.get('dt_s', float('nan')):.3g} s; rows: {_rows_text(estimate.options)}",
    ]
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
