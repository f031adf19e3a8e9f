"""The top bar's link state: each vehicle's link as it is now, in one label of fixed width.

Each live vehicle's line (:func:`link_state_text`) gives its round trip by TIMESYNC and the
messages lost, and — in amber — how old the newest data is once it arrived more than
:data:`LATE_DATA_S` late, or — in red — NO LINK.  The label's width is fixed (a changing text
never re-lays out the window); what does not fit ends in "…" (:func:`elide_pieces`), and its
tooltip has every vehicle's whole line.
"""

from __future__ import annotations

import html
import math

from PySide6 import QtCore, QtGui, QtWidgets

from gcs.vehicle import LINK_LOST_S, VehicleState

#: A vehicle's link is "late" in the top bar (amber, with the data's age) once its newest data
#: arrived more than this after the vehicle's time of it, or its round trip is longer, s: well
#: above what a sound link and the station's own polling on a loaded machine add (tens to a
#: few hundred ms), far below the 10 s a pilot was left flying by without a word (Cockpit
#: #2618), and shorter than LINK_LOST_S, so a link is seen late before it is seen lost.
LATE_DATA_S = 1.0
#: The top bar's link state, fixed (a changing text never re-lays out the window): about two
#: vehicles' lines; what does not fit ends in "…", and the tooltip has every vehicle's line.
LINK_STATE_WIDTH_PX = 520
_NO_LINK_CSS = "background:#c00000; color:white"  #: a silent link, in the top bar
_LATE_CSS = "background:#ffb74d; color:#3e1f00; font-weight:bold"  #: a late one
_LINK_SEPARATOR = (" \u00a0│\u00a0 ", "")
_LINK_STATE_HELP = (
    "Each vehicle's link now: the round trip of a TIMESYNC request (once a second; — while "
    "the vehicle does not answer them), the messages lost by their sequence numbers over 5 s, "
    "and how old the newest data is once it arrived more than {late:g} s after the vehicle's "
    "time of it or the round trip is longer (amber), or NO LINK after {lost:g} s of silence "
    "(red).")


def link_state_pieces(state: VehicleState, now_s: float) -> list[tuple[str, str]]:
    """One vehicle's link now, for the top bar, as (plain text, CSS of its span or "") pieces:
    ``vehicle 1: rtt 12 ms · lost 0.3 %``; amber ``vehicle 1: LATE, data 2.4 s old · rtt …``
    once its newest data arrived more than LATE_DATA_S after the vehicle's time of it, or the
    round trip is longer; red ``NO LINK 4 s`` while it is silent.

    Parameters
    ----------
    state : VehicleState
    now_s : float
        Session time, s.

    Returns
    -------
    list of (str, str)
        Its pieces in order; the first one's CSS says the state (red, amber or "").
    """
    rtt = state.round_trip_s(now_s)
    rtt_text = (f"rtt {rtt * 1e3:.0f} ms" if math.isfinite(rtt) and rtt < 10.0
                else f"rtt {rtt:.0f} s" if math.isfinite(rtt) else "rtt —")
    loss = state.link.loss_pct(now_s)
    loss_text = f"lost {loss:.1f} %" if math.isfinite(loss) else "lost —"
    name = f"vehicle {state.sysid}"
    silent = state.silent_s(now_s)
    if state.t_last_s is None:
        return [(f"{name}: waiting", "")]
    if silent > LINK_LOST_S:
        return [(f"\u00a0{name}: NO LINK {silent:.0f} s\u00a0", _NO_LINK_CSS), (f" {rtt_text}", "")]
    late = max(state.data_lag_s(), rtt if math.isfinite(rtt) else 0.0)
    if late > LATE_DATA_S:
        age = max(late, state.data_age_s(now_s))
        return [(f"\u00a0{name}: LATE, data {age:.1f} s old\u00a0", _LATE_CSS),
                (f" {rtt_text} · {loss_text}", "")]
    return [(f"{name}: {rtt_text} · {loss_text}", "")]


def rich_text(pieces: list[tuple[str, str]]) -> str:
    """The pieces of :func:`link_state_pieces` as the label's rich text.

    Parameters
    ----------
    pieces : list of (str, str)
        (plain text, CSS of its span or "").

    Returns
    -------
    str
        Qt rich text: each piece escaped, those with a CSS in a span of it.
    """
    return "".join(f"<span style='{css}'>{html.escape(text)}</span>" if css
                   else html.escape(text) for text, css in pieces)


def link_state_text(state: VehicleState, now_s: float) -> str:
    """One vehicle's link now, for the top bar, as rich text.

    Parameters
    ----------
    state : VehicleState
    now_s : float
        Session time, s.

    Returns
    -------
    str
        :func:`rich_text` of :func:`link_state_pieces`.
    """
    return rich_text(link_state_pieces(state, now_s))


def elide_pieces(pieces: list[tuple[str, str]], metrics: QtGui.QFontMetrics,
                 bold: QtGui.QFontMetrics, width_px: int) -> list[tuple[str, str]]:
    """``pieces`` as they fit in ``width_px`` (px): all of them, or as many characters as fit
    followed by "…".

    Parameters
    ----------
    pieces : list of (str, str)
        (plain text, CSS of its span or ""), :func:`link_state_pieces`.
    metrics, bold : QFontMetrics
        Of the label's font, and of it in bold (a CSS with ``bold``).
    width_px : int
        The room, px.

    Returns
    -------
    list of (str, str)
        ``pieces`` unchanged if they fit, else the most of their first characters that fit,
        each in its piece's CSS, then a plain "…".
    """
    def width(ps: list[tuple[str, str]]) -> int:
        return sum((bold if "bold" in css else metrics).horizontalAdvance(text)
                   for text, css in ps)

    def head(n: int) -> list[tuple[str, str]]:  # the first n characters
        out = []
        for text, css in pieces:
            if n <= 0:
                break
            out.append((text[:n], css))
            n -= len(text)
        return out

    if width(pieces) <= width_px:
        return pieces
    room = width_px - metrics.horizontalAdvance("…")
    lo, hi = 0, sum(len(text) for text, _ in pieces)
    while lo < hi:  # the most characters that fit with the ellipsis
        mid = (lo + hi + 1) // 2
        if width(head(mid)) <= room:
            lo = mid
        else:
            hi = mid - 1
    return [*head(lo), ("…", "")]


class LinkStateLabel(QtWidgets.QLabel):
    """The label of the top bar that shows the live vehicles' links (module docstring)."""

    def __init__(self) -> None:
        super().__init__()
        self.setTextFormat(QtCore.Qt.TextFormat.RichText)
        self.setFixedWidth(LINK_STATE_WIDTH_PX)  # its text changes 10 times a second

    def show_states(self, states: list[VehicleState], now: float) -> None:
        """Show the links of ``states`` (in tab order) at session time ``now``, s."""
        lines = [link_state_pieces(s, now) for s in states]
        # red, then amber, then the rest (each in tab order): what is cut for width is never a
        # vehicle that has lost its link
        lines.sort(key=lambda line: (line[0][1] != _NO_LINK_CSS, line[0][1] != _LATE_CSS))
        pieces = [p for k, line in enumerate(lines) for p in ([_LINK_SEPARATOR] if k else [])
                  + line]
        font = self.font()
        bold = QtGui.QFont(font)
        bold.setBold(True)
        # A few pixels short of the label: the widths of the pieces add up to within that of
        # the laid-out text.
        shown = elide_pieces(pieces, QtGui.QFontMetrics(font), QtGui.QFontMetrics(bold),
                             self.contentsRect().width() - 4)
        state_text = rich_text(shown)
        if self.text() != state_text:
            self.setText(state_text)
        # Every vehicle's whole line, those cut off too (their lines change unseen).
        tip = "\n".join([" ".join("".join(text for text, _ in line).split()) for line in lines]
                        + ["", _LINK_STATE_HELP.format(late=LATE_DATA_S, lost=LINK_LOST_S)])
        if self.toolTip() != tip:
            self.setToolTip(tip)
