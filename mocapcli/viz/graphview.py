"""A self-contained HTML page of a motion graph: its clips as timelines, transitions as arcs.

:func:`render_graph_html` draws a :class:`~mocapcli.ops.graph.model.MotionGraph` (read by
its attributes: viz does not import ops) as one static SVG inside an HTML page, in the
style of the player (:mod:`mocapcli.viz.html`): no script, no network, a
Content-Security-Policy with the hash of the page's own style sheet. Each clip is a
horizontal bar, as long as its duration, with its cut points (nodes) as ticks and the
stretches the graph keeps darker; each transition is an arc from the frame it leaves to
the frame it enters, coloured from green (cheap) to red (the most expensive), and
hovering one shows its clips, frames and cost. A table summarizes the graph.

The output is deterministic: the same graph gives the same bytes.
"""

from __future__ import annotations

import base64
import hashlib
import html
from typing import Any

import numpy as np

__all__ = ["render_graph_html", "MAX_ARCS"]

#: Transitions drawn at most (the cheapest first): beyond this the page gets heavy
#: and the picture no clearer; the summary says how many were left out.
MAX_ARCS = 20000
_ROW = 34          # pixels per clip
_LEFT = 230        # room for the clip names
_WIDTH = 1100      # pixels of the longest clip
_TOP = 20
_PIECE, _TRANSITION = 0, 1   # edge kinds (mocapcli.ops.graph.model.PIECE, TRANSITION)

_STYLE = """
body { margin: 0; background: #f3f3f0; color: #222;
  font: 13px/1.35 system-ui, -apple-system, "Segoe UI", "DejaVu Sans", sans-serif; }
main { padding: 12px 18px; }
h1 { font-size: 16px; margin: 4px 0 10px; }
table { border-collapse: collapse; margin-bottom: 12px; }
td { padding: 1px 12px 1px 0; vertical-align: top; }
td:first-child { color: #666; }
svg { background: #fff; border-radius: 6px; }
.clip { fill: #d9d9d4; } .kept { fill: #8a8f99; }
.name { font-size: 11px; fill: #333; dominant-baseline: middle; text-anchor: end; }
.node { stroke: #222; stroke-width: 1; }
.arc { fill: none; stroke-width: 1; stroke-opacity: 0.35; }
.arc:hover { stroke-width: 3; stroke-opacity: 1; }
.axis { font-size: 10px; fill: #777; }
"""


def _colour(t: float) -> str:
    """Green (0) through yellow to red (1)."""
    t = min(max(t, 0.0), 1.0)
    r = int(round(255 * min(1.0, 2 * t)))
    g = int(round(180 * min(1.0, 2 * (1 - t))))
    return f"#{r:02x}{g:02x}30"


def _csp_hash(text: str) -> str:
    return "sha256-" + base64.b64encode(hashlib.sha256(text.encode()).digest()).decode()


def render_graph_html(graph: Any, *, title: str | None = None,
                      summary: dict | None = None) -> str:
    """The HTML page of ``graph`` (see the module docstring).

    Parameters
    ----------
    graph : MotionGraph
    title : str, optional
        The page's title (default: the number of clips and transitions).
    summary : dict, optional
        Rows for the summary table (``graph info``'s report); default: what the graph
        itself holds (clips, frames, nodes, edges, threshold).
    """
    clips = graph.clips
    ft = float(clips[0].frame_time)
    longest = max(c.n_frames for c in clips) * ft
    scale = _WIDTH / max(longest, ft)
    kind = np.asarray(graph.edge_kind)
    cost = np.asarray(graph.edge_cost)
    e_from, e_to = np.asarray(graph.edge_from), np.asarray(graph.edge_to)
    node_clip, node_frame = np.asarray(graph.node_clip), np.asarray(graph.node_frame)
    transitions = np.flatnonzero(kind == _TRANSITION)
    drawn = transitions[np.lexsort((transitions, cost[transitions]))][:MAX_ARCS]
    # The colour scale: the dearest transition is red (a graph of exact matches: all green).
    top_cost = max(float(cost[transitions].max()) if len(transitions) else 0.0, 1e-9)

    def x(frame: float) -> float:
        return _LEFT + frame * ft * scale

    def y(clip: int) -> float:
        return _TOP + clip * _ROW + _ROW / 2

    height = _TOP * 2 + len(clips) * _ROW + 20
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{_LEFT + _WIDTH + 30}" '
             f'height="{height}" role="img" aria-label="motion graph">']
    for c, clip in enumerate(clips):
        parts.append(f'<text class="name" x="{_LEFT - 8}" y="{y(c):.1f}">'
                     f'{html.escape(graph.clip_names[c])}</text>')
        parts.append(f'<rect class="clip" x="{_LEFT}" y="{y(c) - 5:.1f}" '
                     f'width="{clip.n_frames * ft * scale:.1f}" height="10"/>')
    for e in np.flatnonzero(kind == _PIECE):
        a, b = int(e_from[e]), int(e_to[e])
        c = int(node_clip[a])
        parts.append(f'<rect class="kept" x="{x(node_frame[a]):.1f}" y="{y(c) - 5:.1f}" '
                     f'width="{max(x(node_frame[b]) - x(node_frame[a]), 0.5):.1f}" '
                     'height="10"/>')
    for e in drawn:
        a, b = int(e_from[e]), int(e_to[e])
        ca, cb = int(node_clip[a]), int(node_clip[b])
        x1, y1, x2, y2 = x(node_frame[a]), y(ca), x(node_frame[b]), y(cb)
        if ca == cb:
            cx, cy = (x1 + x2) / 2, y1 - min(abs(x2 - x1) / 2, _ROW * 1.5) - 6
        else:
            cx, cy = (x1 + x2) / 2 + (y2 - y1) * 0.15, (y1 + y2) / 2
        tip = (f"{graph.clip_names[ca]} frame {int(node_frame[a])} \u2192 "
               f"{graph.clip_names[cb]} frame {int(node_frame[b])}: cost "
               f"{float(cost[e]):.4f} m")
        parts.append(f'<path class="arc" stroke="{_colour(float(cost[e]) / top_cost)}" '
                     f'd="M{x1:.1f} {y1:.1f}Q{cx:.1f} {cy:.1f} {x2:.1f} {y2:.1f}">'
                     f'<title>{html.escape(tip)}</title></path>')
    for n in range(len(node_clip)):
        parts.append(f'<line class="node" x1="{x(node_frame[n]):.1f}" '
                     f'y1="{y(int(node_clip[n])) - 7:.1f}" x2="{x(node_frame[n]):.1f}" '
                     f'y2="{y(int(node_clip[n])) + 7:.1f}"/>')
    for s in range(int(longest) + 1):
        parts.append(f'<text class="axis" x="{x(s / ft):.1f}" y="{height - 8}">{s} s</text>')
    parts.append("</svg>")

    params = dict(graph.params)
    rows = summary if summary is not None else {
        "clips": len(clips),
        "frames": int(sum(c.n_frames for c in clips)),
        "nodes": len(node_clip),
        "transitions": len(transitions),
        "threshold": f"{params.get('threshold_m', float('nan')):.4g} m "
                     f"({params.get('threshold_chosen', '?')})",
    }
    if len(drawn) < len(transitions):
        rows = {**rows, "drawn": f"the {len(drawn)} cheapest of {len(transitions)} "
                                 "transitions"}
    table = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(str(v))}</td></tr>"
                    for k, v in rows.items())
    page_title = title if title is not None else \
        f"motion graph: {len(clips)} clips, {len(transitions)} transitions"
    csp = f"default-src 'none'; style-src '{_csp_hash(_STYLE)}'"
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<meta http-equiv=\"Content-Security-Policy\" content=\"{html.escape(csp)}\">\n"
            "<meta name=\"generator\" content=\"mocapcli graph view\">\n"
            f"<title>{html.escape(page_title)}</title>\n<link rel=\"icon\" href=\"data:,\">\n"
            f"<style>{_STYLE}</style>\n</head>\n<body><main>\n"
            f"<h1>{html.escape(page_title)}</h1>\n<table>{table}</table>\n"
            + "\n".join(parts) + "\n</main></body>\n</html>\n")
