"""The state chart drawn without Graphviz: every state and transition, highlightable."""

import xml.etree.ElementTree as ElementTree

from app.chart_svg import chart_svg
from app.dashboard import HIGHLIGHT, highlight
from states.chart import EvaChart


def test_every_state_and_transition_is_drawn_and_one_state_highlighted():
    svg = chart_svg(EvaChart)
    root = ElementTree.fromstring(svg)  # well-formed
    svg_ns = "{http://www.w3.org/2000/svg}"
    groups = [(g.get("class"), g.find(f"{svg_ns}title").text) for g in root.iter(f"{svg_ns}g")]
    nodes = {title for kind, title in groups if kind == "node"}
    assert nodes == {state.id for state in EvaChart.states}
    edges = {title for kind, title in groups if kind == "edge"}
    assert {"start->main", "main->response", "follow_face->response", "response->end"} <= edges
    marked = highlight(svg, "who_am_i")
    assert marked.count(HIGHLIGHT) == 1
    start = marked.index("<title>who_am_i</title>")
    assert start < marked.index(HIGHLIGHT) < marked.index("</g>", start)


def test_nodes_do_not_overlap():
    import re

    corners = [
        (float(x), float(y))
        for x, y in re.findall(
            r'<path fill="white" [^>]*d="M([\d.]+),([\d.]+)', chart_svg(EvaChart)
        )
    ]
    assert len(corners) == len(list(EvaChart.states))
    for i, (x1, y1) in enumerate(corners):
        for x2, y2 in corners[i + 1 :]:
            assert abs(x1 - x2) >= 130 or abs(y1 - y2) >= 36
