"""Markdown → HTML for ``index.html``: headings with a table of contents, tables, figures
with captions, CSV links under tables. A small subset of Markdown: what the sections write."""
from __future__ import annotations

import html
import re

__all__ = ["to_html"]

_STYLE = ("body{font-family:sans-serif;max-width:1200px;margin:auto;padding:0 1em;line-height:1.4}"
          "table{border-collapse:collapse;font-size:12px;margin:0.5em 0;display:block;overflow-x:auto;max-width:100%}td,th{border:1px solid #ccc;padding:2px 6px}td{white-space:nowrap}"
          "th{background:#f2f2f2}figure{margin:1em 0}figure img{max-width:100%}figcaption{font-size:13px;color:#444}"
          "nav{background:#f8f8f8;padding:0.5em 1em;border:1px solid #ddd}nav ul{margin:0.2em 0}"
          ".csv{font-size:12px}code{background:#f4f4f4}")


def _slug(text):
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def _inline(t):
    t = html.escape(t)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"\[([^\]]*)\]\(([^)]+)\)", r"<a href='\2'>\1</a>", t)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", t)


def to_html(md: str, title="edema-verify report") -> str:
    body, toc, in_table = [], [], False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if all(set(c) <= set("-:") and c for c in cells):
                continue
            if not in_table:
                body.append("<table>")
                in_table = True
                body.append("<tr>" + "".join(f"<th>{_inline(c)}</th>" for c in cells) + "</tr>")
            else:
                body.append("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        fig = re.match(r"!\[([^\]]*)\]\(([^)]+)\)", line.strip())
        head = re.match(r"(#+) (.*)", line)
        if fig:
            cap = fig.group(1)
            body.append(f"<figure><img alt='{html.escape(cap)}' src='{html.escape(fig.group(2))}'>"
                        f"<figcaption>{_inline(cap)}</figcaption></figure>")
        elif head:
            n, text = len(head.group(1)), head.group(2)
            slug = _slug(text)
            if n <= 3:
                toc.append((n, text, slug))
            body.append(f"<h{n} id='{slug}'>{_inline(text)}</h{n}>")
        elif line.startswith("CSV: "):
            body.append(f"<p class='csv'>{_inline(line)}</p>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    if in_table:
        body.append("</table>")
    nav = ["<nav><b>Contents</b><ul>"]
    for n, text, slug in toc[1:]:
        nav.append(f"<li style='margin-left:{(n - 2) * 1.5}em'><a href='#{slug}'>{_inline(text)}</a></li>")
    nav.append("</ul></nav>")
    head = (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{_STYLE}</style></head><body>")
    first = body[:1]
    return "\n".join([head] + first + nav + body[1:] + ["</body></html>"])
