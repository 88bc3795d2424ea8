"""Reproduction rows as claims: what a paper states, of which kind, and whether ours holds it.

Every row of every ``fo-envs reproduce`` is built by :func:`claim_row`, the one place that
computes ``holds`` (never typed in) and ``diff_pct``. Kinds of claim:

- ``value``: ours should equal the paper's number within ``tolerance_pct`` (relative);
- ``ratio``: the same test, for a paper's ratio between two quantities ("nearly halved": 0.5);
- ``upper_bound`` / ``lower_bound``: ours <= paper / ours >= paper (the bound as printed);
- ``direction``: ``paper`` is the sign (+1 or -1) of a change between two cases and ``ours``
  is that change; it holds when the signs agree (a zero change holds neither sign);
- ``info``: ours alone (no paper value): ``paper``, ``diff_pct`` and ``holds`` are None.

The tolerance is about how precisely the paper states its number, never about ours; each
reproduce module picks one of the constants below per row and says why in a comment.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

CLAIM_KINDS = ("value", "ratio", "upper_bound", "lower_bound", "direction", "info")
#: the kinds whose test is "within tolerance_pct of the paper's number"
RELATIVE_KINDS = ("value", "ratio")

#: a table entry, or a result the text quotes to 3 or more significant digits ("15.89 N"):
#: the paper's own computation of the stated case, so a re-simulation should agree to a few
#: percent (integration step, sampling of peaks)
TABLE_TOL = 5.0
#: a plain number with 1-2 significant digits that the text reads off the paper's own plot
#: ("reaches 1.9 m/s", "exceeds ... by 20 N"): a plot's resolution, about a tenth
READ_TOL = 10.0
#: a number the paper itself qualifies ("approximately", "about", "~", "roughly", "nearly",
#: "double"): a rounded figure, good to about a quarter
APPROX_TOL = 25.0
#: an equality that holds by the paper's own equations (a steady state equal to F/k, two
#: schemes equal in exact arithmetic): exact in the paper; 0.1 % is far below any plot's
#: resolution and leaves room for the finite length of our episodes
IDENTITY_TOL = 0.1
#: a yes/no outcome (crash, stopped inside the workspace): ours must be the paper's
EXACT = 0.0


def _finite(x) -> bool:
    return x is not None and isinstance(x, (int, float, np.floating, np.integer)) and math.isfinite(x)


def holds(claim: str, paper: float | None, ours: float, tolerance_pct: float | None = None) -> bool | None:
    """Whether ``ours`` holds the paper's claim (None for ``info``). A non-finite ``ours``
    (a diverged case) holds no claim."""
    _check(claim, paper, tolerance_pct)
    if claim == "info":
        return None
    if not _finite(ours):
        return False
    if claim in RELATIVE_KINDS:
        return bool(abs(ours - paper) <= tolerance_pct / 100.0 * abs(paper))
    if claim == "upper_bound":
        return bool(ours <= paper)
    if claim == "lower_bound":
        return bool(ours >= paper)
    return bool(ours * paper > 0)  # direction


def _check(claim, paper, tolerance_pct) -> None:
    if claim not in CLAIM_KINDS:
        raise ValueError(f"unknown claim {claim!r}; valid: {', '.join(CLAIM_KINDS)}")
    if claim == "info":
        if paper is not None or tolerance_pct is not None:
            raise ValueError("an 'info' row is ours alone: paper and tolerance_pct must be None, got "
                             f"paper={paper!r}, tolerance_pct={tolerance_pct!r}")
        return
    if not _finite(paper):
        raise ValueError(f"a {claim!r} claim needs a finite paper value, got {paper!r} "
                         "(use claim='info' for a row that is ours alone)")
    if claim in RELATIVE_KINDS:
        if not _finite(tolerance_pct) or tolerance_pct < 0:
            raise ValueError(f"a {claim!r} claim needs tolerance_pct >= 0 (how precisely the paper "
                             f"states it), got {tolerance_pct!r}")
    elif tolerance_pct is not None:
        raise ValueError(f"a {claim!r} claim takes no tolerance_pct (the bound or sign is as the paper "
                         f"states it), got {tolerance_pct!r}")
    if claim == "direction" and paper not in (1, -1):
        raise ValueError(f"a 'direction' claim's paper value is the sign +1 or -1, got {paper!r}")


def diff_pct(claim: str, paper: float | None, ours: float) -> float | None:
    """100 (ours - paper) / paper for value and ratio claims; None where it has no meaning
    (bounds, directions, info rows, a paper value of 0, a non-finite ours)."""
    if claim not in RELATIVE_KINDS or not _finite(paper) or paper == 0 or not _finite(ours):
        return None
    return 100.0 * (ours - paper) / paper


def claim_row(case: str, quantity: str, unit: str, paper: float | None, ours: float, claim: str,
              tolerance_pct: float | None = None, note: str = "", **extra) -> dict:
    """One reproduction row: the claim, the paper's number, ours, the difference and whether
    it holds (both computed here). ``extra`` keys follow (scenario-specific columns)."""
    ours = float(ours)
    paper = None if paper is None else float(paper)
    tol = None if tolerance_pct is None else float(tolerance_pct)
    return dict(case=case, quantity=quantity, unit=unit, claim=claim, paper=paper, ours=ours,
                tolerance_pct=tol, diff_pct=diff_pct(claim, paper, ours),
                holds=holds(claim, paper, ours, tol), note=note, **extra)


def claim_text(row: Mapping) -> str:
    """A short column for printed tables: 'value 5% yes', 'upper_bound no', 'info'."""
    if row["claim"] == "info":
        return "info"
    tol = f" {row['tolerance_pct']:g}%" if row.get("tolerance_pct") is not None else ""
    return f"{row['claim']}{tol} {'yes' if row['holds'] else 'NO'}"


def num(x, spec: str = ".4g", empty: str = "-") -> str:
    """Format a number for a printed table; ``empty`` for None or NaN."""
    return format(x, spec) if _finite(x) else empty


def jsonable(obj):
    """``obj`` with numpy types made Python and non-finite floats made None (valid JSON)."""
    if isinstance(obj, Mapping):
        return {str(k) if not isinstance(k, str) else k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


# ---- the summary across papers ---------------------------------------------------------------
def _counts(rows: Iterable[Mapping]) -> dict:
    rows = [r for r in rows if r["claim"] != "info"]
    values = [r for r in rows if r["claim"] == "value"]
    within = [abs(r["diff_pct"]) if r["diff_pct"] is not None else (0.0 if r["holds"] else math.inf)
              for r in values]  # a value of 0 has no diff_pct: it is within iff it holds (ours == 0)
    return {"claims": len(rows), "hold": sum(bool(r["holds"]) for r in rows),
            "value_claims": len(values), "value_within_10": sum(w <= 10.0 for w in within),
            "value_within_25": sum(w <= 25.0 for w in within)}


def summarize(rows_by_scenario: Mapping[str, list[Mapping]], papers: Mapping[str, str]) -> dict:
    """Per paper (scenarios grouped by ``papers[scenario]``) and in total: claims, how many
    hold, the value claims within 10 % and 25 % of the paper's, and the failing rows."""
    groups: dict[str, list[str]] = {}
    for scenario in rows_by_scenario:
        groups.setdefault(papers.get(scenario, scenario), []).append(scenario)
    out = []
    for paper, scenarios in groups.items():
        tagged = [dict(r, scenario=s) for s in scenarios for r in rows_by_scenario[s]]
        failing = [{k: r.get(k) for k in ("scenario", "case", "quantity", "unit", "claim", "paper", "ours",
                                          "tolerance_pct", "diff_pct", "note")}
                   for r in tagged if r["holds"] is False]
        out.append({"paper": paper, "scenarios": scenarios, **_counts(tagged), "failing": failing})
    every = [r for rows in rows_by_scenario.values() for r in rows]
    return {"papers": out, "total": _counts(every)}


def format_summary(summary: Mapping) -> str:
    """The summary as a Markdown table, then the failing rows with their notes."""
    head = ("| paper | reproductions | claims | hold | value claims | within 10 % | within 25 % |\n"
            "|---|---|---|---|---|---|---|")
    lines = [head]

    def line(name, scen, c):
        lines.append(f"| {name} | {scen} | {c['claims']} | {c['hold']} | {c['value_claims']} | "
                     f"{c['value_within_10']} | {c['value_within_25']} |")

    for p in summary["papers"]:
        line(p["paper"], ", ".join(p["scenarios"]), p)
    line("**total**", "", summary["total"])
    lines.append("\nClaims that fail:")
    for p in summary["papers"]:
        for r in p["failing"]:
            tol = f" +-{r['tolerance_pct']:g} %" if r["tolerance_pct"] is not None else ""
            diff = f" ({r['diff_pct']:+.0f} %)" if r["diff_pct"] is not None else ""
            note = f"; {r['note']}" if r["note"] else ""
            lines.append(f"  {r['scenario']}: {r['case']} / {r['quantity']}: {r['claim']}{tol} paper "
                         f"{num(r['paper'], '.4g')}, ours {num(r['ours'], '.4g')} {r['unit']}{diff}{note}")
    return "\n".join(lines)
