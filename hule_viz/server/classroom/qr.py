"""The join URL's QR code: as text for the terminal and as SVG for the teacher's page (segno)."""

from __future__ import annotations

import io

__all__ = ["qr_svg", "qr_text"]


def qr_text(data: str) -> str:
    """``data`` as a QR code drawn with block characters (two modules per character row)."""
    import segno

    qr = segno.make(data, error="m")
    rows = [[bool(v) for v in row] for row in qr.matrix_iter(scale=1, border=2)]
    if len(rows) % 2:
        rows.append([False] * len(rows[0]))
    chars = {(True, True): "\u2588", (True, False): "\u2580", (False, True): "\u2584",
             (False, False): " "}  # fmt: skip
    lines = []
    for top, bottom in zip(rows[0::2], rows[1::2], strict=True):
        lines.append("".join(chars[(a, b)] for a, b in zip(top, bottom, strict=True)))
    # dark modules as ink: most terminals draw light text on dark, so invert
    inv = str.maketrans({"\u2588": " ", " ": "\u2588", "\u2580": "\u2584", "\u2584": "\u2580"})
    return "\n".join(line.translate(inv) for line in lines)


def qr_svg(data: str, scale: int = 6) -> str:
    """``data`` as a QR code in SVG."""
    import segno

    buf = io.BytesIO()
    segno.make(data, error="m").save(buf, kind="svg", scale=scale, border=2, xmldecl=False)
    return buf.getvalue().decode()
