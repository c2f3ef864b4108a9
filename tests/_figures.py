"""What every figure of every command must have to be sent on (matplotlib's object model, no
image comparison): a title on each axes or the figure, a label on each axis that holds
data, a unit or qualifier in brackets on each y label, and the event lines named."""

from __future__ import annotations

EVENTS = {"release", "impact", "stop"}


def problems(fig, *, events: bool = False) -> list[str]:
    """The ways ``fig`` falls short; empty when it is fit to send.  ``events``: the figure
    draws the launch's event lines, which its first axes' legend must name."""
    found = []
    suptitle = fig.get_suptitle() if hasattr(fig, "get_suptitle") else ""
    axes = [ax for ax in fig.get_axes() if ax.get_visible() and ax.has_data()]
    if not axes:
        return ["no axes with data"]
    rows: dict[float, list[str]] = {}  # a grid's row shares the y label of its first axes
    for ax in axes:
        rows.setdefault(round(ax.get_position().y0, 3), []).append(ax.get_ylabel())
    for i, ax in enumerate(axes):
        title = next(
            (ax.get_title(loc) for loc in ("center", "left", "right") if ax.get_title(loc)), ""
        )
        where = f"axes {i} ({title or ax.get_ylabel() or '?'})"
        if not (title or suptitle):
            found.append(f"{where}: no title")
        label = ax.get_ylabel() or next((y for y in rows[round(ax.get_position().y0, 3)] if y), "")
        if not label:
            found.append(f"{where}: no y label")
        elif "(" not in label:
            found.append(f"{where}: no unit in the y label {label!r}")
    if not any(ax.get_xlabel() for ax in axes):
        found.append("no x label on any axes")
    if events:
        legend = axes[0].get_legend()
        names = {t.get_text() for t in legend.get_texts()} if legend else set()
        if not EVENTS <= names:
            found.append(f"the legend names {sorted(names)}, not the events")
    return found
