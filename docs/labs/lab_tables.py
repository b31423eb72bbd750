"""Shared by the lab scripts' table printers (standard library only): read a case's metrics, format a number."""
import json
from pathlib import Path


def metrics(out, name):
    """The metrics.json of case ``name`` in the results folder ``out``, or None if the case did not run."""
    p = Path(out) / name / "metrics.json"
    return json.loads(p.read_text()) if p.exists() else None


def fmt(x, digits=3):
    """A number for a table: ``digits`` significant digits, scientific below 1e-3 and from 1e4; None is —."""
    if x is None:
        return "—"
    x = float(x)
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e4):
        return f"{x:.2e}"
    return f"{x:.{digits}g}"
