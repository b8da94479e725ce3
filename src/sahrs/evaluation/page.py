"""The HTML page of a report: sections, numbered figures, one self-contained file.

A page is a list of :class:`Section` (title + HTML body). :func:`figure_html` turns a
Matplotlib figure into an embedded (base64 PNG) figure with its title and caption;
:func:`render_html` numbers the figures in page order and renders the page with no
external resource; :func:`write_report` writes it atomically. The sections themselves
are built in :mod:`sahrs.evaluation.report`.
"""

from __future__ import annotations

import datetime as _dt
import html
import os
import re
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Section", "figure_html", "page_figures", "render_html", "write_report"]


@dataclass(frozen=True)
class Section:
    """One part of the page. ``body`` is HTML (already escaped where it holds user text)."""

    title: str
    body: str
    id: str = ""


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0;color:#222;background:#fafafa}
header{background:#1d3557;color:#fff;padding:16px 28px}
header h1{margin:0;font-size:22px} header p{margin:4px 0 0;opacity:.85;font-size:13px}
main{max-width:1120px;margin:0 auto;padding:10px 28px 40px}
nav{font-size:13px;margin:10px 0} nav a{margin-right:12px;color:#1d3557}
section{background:#fff;border:1px solid #e3e3e3;border-radius:6px;padding:12px 18px;margin:14px 0}
h2{font-size:18px;margin:4px 0 10px;color:#1d3557} h3{font-size:15px;margin:12px 0 6px}
table{border-collapse:collapse;font-size:13px;margin:6px 0}
th,td{border:1px solid #ddd;padding:3px 8px;text-align:right} th{background:#f0f3f7}
td.l,th.l{text-align:left}
.PASS{color:#0a7d28;font-weight:600} .FAIL{color:#c0161b;font-weight:700} .NA{color:#888}
.badge{display:inline-block;padding:3px 10px;border-radius:12px;margin-right:8px;font-weight:600;color:#fff}
.badge.PASS{background:#2a9d45;color:#fff} .badge.FAIL{background:#c0161b;color:#fff}
img{max-width:100%;height:auto;display:block;margin:6px 0}
figure{margin:0 0 8px}
.note{font-size:12px;color:#555}
figcaption{font-size:12px;color:#444;margin:0 0 14px}
.fignum{font-weight:600;color:#1d3557}
pre.repro{background:#f4f6f9;border:1px solid #dde3ea;padding:8px 10px;font-size:12px;white-space:pre-wrap;overflow-wrap:anywhere}
td.num{font-variant-numeric:tabular-nums}
tr.own td{background:#eef5ff;font-weight:600}
"""


def _e(text) -> str:
    return html.escape(str(text))


def _img(fig, alt: str) -> str:
    from sahrs.evaluation.plots import to_data_uri

    uri = to_data_uri(fig)
    fig.clear()
    return f'<img alt="{_e(alt)}" src="{uri}">'


_FIGNUM = '<span class="fignum"></span>'


def figure_html(fig, title: str, caption: str = "") -> str:
    """One numbered figure: ``title`` drawn on top of the image (and its ``alt`` text), the
    ``caption`` (HTML) below, after the figure number that :func:`render_html` fills in.

    The caption says how to read the figure; it must not repeat the title.
    """
    fig.suptitle(title, x=0.01, ha="left", fontsize=10.5)
    cap = f"<figcaption>{_FIGNUM} {caption}</figcaption>"
    return f'<figure>{_img(fig, title)}{cap}</figure>'


def page_figures(page: str) -> list[tuple[str, str, str]]:
    """The figures of a rendered page as ``(number, title, caption)`` text triples, in order
    (``number`` as printed, e.g. ``"Figure 3."``; ``title`` the image's ``alt``; ``caption``
    the caption's text after the number). For checking a page's layout."""
    from html.parser import HTMLParser

    class _P(HTMLParser):
        def __init__(self):
            super().__init__(convert_charrefs=True)
            self.out, self.cur, self.where = [], None, None

        def handle_starttag(self, tag, attrs):
            a = dict(attrs)
            if tag == "figure":
                self.cur = {"number": "", "title": "", "caption": ""}
            elif self.cur is not None and tag == "img":
                self.cur["title"] = a.get("alt", "")
            elif self.cur is not None and tag == "figcaption":
                self.where = "caption"
            elif self.cur is not None and tag == "span" and a.get("class") == "fignum":
                self.where = "number"

        def handle_endtag(self, tag):
            if tag == "span" and self.where == "number":
                self.where = "caption"
            elif tag == "figcaption":
                self.where = None
            elif tag == "figure" and self.cur is not None:
                self.out.append((self.cur["number"].strip(), self.cur["title"].strip(),
                                 " ".join(self.cur["caption"].split())))
                self.cur = None

        def handle_data(self, data):
            if self.cur is not None and self.where:
                self.cur[self.where] += data

    parser = _P()
    parser.feed(page)
    return parser.out


def _titled(title: str, label: str) -> str:
    """A figure title naming its flight when the page holds several."""
    return f"{title} — {label}" if label else title


def _number_figures(page: str) -> str:
    count = iter(range(1, 10_000))
    return re.sub(re.escape(_FIGNUM), lambda _m: f'<span class="fignum">Figure {next(count)}.</span>', page)


def render_html(title: str, sections, *, subtitle: str = "") -> str:
    """The whole page, one string (no external resource); figures numbered in page order."""
    from sahrs import __version__

    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    ids = []
    parts = []
    for k, sec in enumerate(sections):
        sid = sec.id or f"s{k}"
        while sid in ids:
            sid += "_"
        ids.append(sid)
        parts.append(f'<section id="{_e(sid)}"><h2>{_e(sec.title)}</h2>{sec.body}</section>')
    nav = "".join(f'<a href="#{_e(i)}">{_e(s.title)}</a>' for i, s in zip(ids, sections))
    return _number_figures(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{_e(title)}</title>"
        f"<style>{_CSS}</style></head><body><header><h1>{_e(title)}</h1>"
        f"<p>{_e(subtitle + ' · ' if subtitle else '')}sahrs {__version__} · {stamp}</p></header>"
        f"<main><nav>{nav}</nav>{''.join(parts)}</main></body></html>\n"
    )


def write_report(out_dir, sections, *, title: str = "sahrs report", subtitle: str = "", files: dict | None = None) -> Path:
    """Write ``out_dir/index.html`` (and ``files``: name -> str/bytes) atomically; return the page's path.

    The folder appears whole or not at all (:func:`sahrs.io.atomic.atomic_dir`); an
    existing one is replaced only by a complete new one.
    """
    from sahrs.io.atomic import atomic_dir

    page = render_html(title, sections, subtitle=subtitle)
    out_dir = Path(out_dir)
    with atomic_dir(out_dir) as tmp:
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)  # a report folder is for sharing, not private like a temp dir
        (tmp / "index.html").write_text(page, encoding="utf-8")
        for name, content in (files or {}).items():
            target = tmp / name
            if isinstance(content, bytes):
                target.write_bytes(content)
            else:
                target.write_text(content, encoding="utf-8")
    return out_dir / "index.html"
