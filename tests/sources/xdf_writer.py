"""A minimal XDF 1.0 writer for tests (no library writes XDF; LabRecorder is a C++ program).

It writes what LabRecorder writes for our purposes: the file header, one stream header per
stream (name, type, channel count, rate, format, channel labels), sample chunks with explicit
timestamps, clock-offset chunks and stream footers, in the layout of the XDF specification
(https://github.com/sccn/xdf/wiki/Specifications): each chunk is a variable-length size, a
2-byte tag and its content, little endian.
"""

from __future__ import annotations

import struct
from xml.sax.saxutils import escape


def _varlen(n: int) -> bytes:
    if n < 256:
        return struct.pack("<BB", 1, n)
    if n < 2**32:
        return struct.pack("<BI", 4, n)
    return struct.pack("<BQ", 8, n)


def _chunk(tag: int, content: bytes) -> bytes:
    body = struct.pack("<H", tag) + content
    return _varlen(len(body)) + body


def _header_xml(name, kind, labels, srate, fmt, source_id, count=None, units=None) -> bytes:
    units = units or [""] * len(labels)
    chans = "".join(f"<channel><label>{escape(c)}</label><type>{escape(kind)}</type>"
                    + (f"<unit>{escape(u)}</unit>" if u else "") + "</channel>" for c, u in zip(labels, units))
    desc = f"<desc><channels>{chans}</channels></desc>" if labels else "<desc/>"
    return (f'<?xml version="1.0"?><info><name>{escape(name)}</name><type>{escape(kind)}</type>'
            f"<channel_count>{len(labels) if count is None else count}</channel_count><nominal_srate>{srate}</nominal_srate>"
            f"<channel_format>{fmt}</channel_format><source_id>{escape(source_id)}</source_id><version>1.1</version>"
            f"<created_at>0</created_at><uid>{escape(source_id)}-uid</uid><session_id>default</session_id>"
            f"<hostname>test</hostname>{desc}</info>").encode()


def write_xdf(path, streams: list[dict]) -> None:
    """streams: dicts with name, type, labels (None on a numeric stream: no channel descriptions),
    optional units, times (seconds), values ((M, C) floats, or a list of str
    for a marker stream), optional srate (0 = irregular), clock_offset (seconds, written at the start
    and the end), chunk (samples per chunk)."""
    out = [b"XDF:", _chunk(1, b'<?xml version="1.0"?><info><version>1.0</version></info>')]
    for sid, s in enumerate(streams, 1):
        is_str = isinstance(s["values"], list) and s["values"] and isinstance(s["values"][0], str)
        fmt = "string" if is_str else "double64"
        unlabelled = s.get("labels", ()) is None and not is_str
        labels = [] if unlabelled else (s.get("labels") or ["marker"])
        count = len(s["values"][0]) if unlabelled else None
        out.append(_chunk(2, struct.pack("<I", sid) + _header_xml(s["name"], s["type"], labels, s.get("srate", 0), fmt,
                                                                s.get("source_id", s["name"]), count, s.get("units"))))
    for sid, s in enumerate(streams, 1):
        times, values = list(s["times"]), s["values"]
        off = s.get("clock_offset", 0.0)
        if len(times):
            out.append(_chunk(4, struct.pack("<Idd", sid, times[0] - 1.0, off)))
        step = int(s.get("chunk", 64))
        for i in range(0, len(times), step):
            body = bytearray(struct.pack("<I", sid) + _varlen(min(step, len(times) - i)))
            for k in range(i, min(i + step, len(times))):
                body += struct.pack("<Bd", 8, float(times[k]))
                if isinstance(values[k], str):
                    b = values[k].encode()
                    body += _varlen(len(b)) + b
                else:
                    body += struct.pack(f"<{len(values[k])}d", *map(float, values[k]))
            out.append(_chunk(3, bytes(body)))
        if len(times):
            out.append(_chunk(4, struct.pack("<Idd", sid, times[-1] + 1.0, off)))
        footer = (f'<?xml version="1.0"?><info><first_timestamp>{times[0] if times else 0}</first_timestamp>'
                  f"<last_timestamp>{times[-1] if times else 0}</last_timestamp><sample_count>{len(times)}</sample_count>"
                  "</info>").encode()
        out.append(_chunk(6, struct.pack("<I", sid) + footer))
    with open(path, "wb") as fh:
        fh.write(b"".join(out))
