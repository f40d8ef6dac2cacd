"""The state chart as SVG without Graphviz: states in layers by distance from the initial one.

Graphviz's `dot` draws a nicer chart, but a bare machine has none; this is what the
dashboard and `eva diagram --format svg` show then. Nodes are written as Graphviz writes
them (`<g class="node"><title>state</title><path fill="white" ...>`), so
`app.dashboard.highlight` marks the current state in either drawing.
"""

from __future__ import annotations

import logging
import shutil
from collections import defaultdict, deque
from html import escape

log = logging.getLogger(__name__)

NODE_W, NODE_H = 130, 36
GAP_X, GAP_Y = 30, 80
MARGIN = 30


def render_chart(chart_class: type) -> str:
    """The chart as SVG: Graphviz's drawing where `dot` is installed, else `chart_svg`."""
    if shutil.which("dot") is None:
        return chart_svg(chart_class)
    from statemachine.contrib.diagram import formatter

    try:
        return formatter.render(chart_class, "svg")
    except Exception as err:  # dot failing: draw it without Graphviz
        log.warning("state chart: Graphviz failed (%s); drawn without it", err)
        return chart_svg(chart_class)


def _graph(chart_class: type) -> tuple[list, dict[tuple[str, str], list[str]]]:
    """(states in document order, {(source, target): event names})."""
    states = list(chart_class.states)
    edges: dict[tuple[str, str], list[str]] = defaultdict(list)
    for state in states:
        for transition in state.transitions:
            events = [_short(e) for e in str(transition.event or "").split() if "." not in e]
            for target in transition.targets:
                names = edges[(state.id, target.id)]
                names.extend(e for e in events if e not in names)
    return states, dict(edges)


def _short(event: str) -> str:
    """An event's name on the drawing: "done_invoke_learn_person" is "done"."""
    return event.split("_", 1)[0] if event.startswith(("done_", "error_")) else event


def _layers(states: list, edges: dict) -> dict[str, int]:
    """Each state's distance from the initial state (unreachable ones below the rest)."""
    start = next((s.id for s in states if s.initial), states[0].id)
    layer = {start: 0}
    queue = deque([start])
    while queue:
        here = queue.popleft()
        for source, target in edges:
            if source == here and target not in layer:
                layer[target] = layer[here] + 1
                queue.append(target)
    bottom = max(layer.values(), default=0) + 1
    return {s.id: layer.get(s.id, bottom) for s in states}


def chart_svg(chart_class: type) -> str:
    """The chart's states and transitions as a self-contained SVG document."""
    states, edges = _graph(chart_class)
    layer = _layers(states, edges)
    rows: dict[int, list[str]] = defaultdict(list)
    for state in states:
        rows[layer[state.id]].append(state.id)
    widest = max(len(row) for row in rows.values())
    width = 2 * MARGIN + widest * NODE_W + (widest - 1) * GAP_X
    height = 2 * MARGIN + len(rows) * NODE_H + (len(rows) - 1) * GAP_Y
    centre: dict[str, tuple[float, float]] = {}
    for depth, row in sorted(rows.items()):
        span = len(row) * NODE_W + (len(row) - 1) * GAP_X
        for i, name in enumerate(row):
            x = (width - span) / 2 + i * (NODE_W + GAP_X) + NODE_W / 2
            centre[name] = (x, MARGIN + depth * (NODE_H + GAP_Y) + NODE_H / 2)
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
        f'viewBox="0 0 {width:.0f} {height:.0f}" font-family="sans-serif" font-size="12">',
        '<defs><marker id="arrow" viewBox="0 0 10 10" refX="10" refY="5" markerWidth="7" '
        'markerHeight="7" orient="auto"><path d="M0,0 L10,5 L0,10 z"/></marker></defs>',
    ]
    for (source, target), events in edges.items():
        parts.append(_edge(source, target, events, centre, (target, source) in edges))
    names = {s.id: s.name for s in states}
    for i, state in enumerate(states):
        x, y = centre[state.id]
        left, top = x - NODE_W / 2, y - NODE_H / 2
        outline = "3" if state.final or state.initial else "1"
        parts.append(
            f'<g id="node{i + 1}" class="node">\n<title>{escape(state.id)}</title>\n'
            f'<path fill="white" stroke="black" stroke-width="{outline}" d="M{left + 8:.1f},'
            f"{top:.1f} h{NODE_W - 16} a8,8 0 0 1 8,8 v{NODE_H - 16} a8,8 0 0 1 -8,8 "
            f'h-{NODE_W - 16} a8,8 0 0 1 -8,-8 v-{NODE_H - 16} a8,8 0 0 1 8,-8 z"/>\n'
            f'<text x="{x:.1f}" y="{y + 4:.1f}" text-anchor="middle">'
            f"{escape(names[state.id])}</text></g>"
        )
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def _edge(source: str, target: str, events: list[str], centre: dict, both_ways: bool) -> str:
    (x1, y1), (x2, y2) = centre[source], centre[target]
    label = escape(", ".join(events))
    title = f"<title>{escape(source)}&#45;&gt;{escape(target)}</title>"
    if source == target:  # a loop on the node's right side, its events said by the title
        x, y = x1 + NODE_W / 2, y1
        path = f"M{x:.1f},{y - 8:.1f} c30,-22 30,38 0,16"
        label, text_at = "", (x, y)
    else:
        # leave and enter at the node's edge facing the other; bend when both ways exist
        down = y2 > y1 or (y2 == y1 and x2 > x1)
        sy = y1 + (NODE_H / 2 if y2 > y1 else -NODE_H / 2 if y2 < y1 else 0)
        ty = y2 + (-NODE_H / 2 if y2 > y1 else NODE_H / 2 if y2 < y1 else 0)
        bend = (25 if down else -25) if both_ways else 0
        mx, my = (x1 + x2) / 2 + bend, (sy + ty) / 2
        path = f"M{x1:.1f},{sy:.1f} Q{mx:.1f},{my:.1f} {x2:.1f},{ty:.1f}"
        # the label near the source, where edges fanning out of one node are apart
        text_at = (0.64 * x1 + 0.36 * mx + 4, 0.64 * sy + 0.36 * my)
    return (
        f'<g class="edge">{title}<path fill="none" stroke="#555" marker-end="url(#arrow)" '
        f'd="{path}"/><text x="{text_at[0]:.1f}" y="{text_at[1]:.1f}" font-size="10" '
        f'fill="#555">{label}</text></g>'
    )
