"""VTK XML PolyData (``.vtp``): the bone meshes OpenSim models ship, read and written.

Read: ``<Points>`` and ``<Polys>`` (``connectivity`` and ``offsets``) in the ``ascii``
and ``binary`` formats, the latter base64 with a UInt32 or UInt64 header, plain or
compressed by ``vtkZLibDataCompressor`` (the form OpenSim's geometry files use);
polygons with more than three corners are fanned into triangles. Anything else (the
``appended`` format, another compressor, no polygons) is refused with a message
naming it. Write: the same, zlib-compressed binary or ascii, for tests and for users who
want their meshes back in OpenSim.
"""

from __future__ import annotations

import base64
import struct
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import numpy as np

__all__ = ["VtpError", "read_vtp", "write_vtp"]

_TYPES = {
    "Float32": np.float32,
    "Float64": np.float64,
    "Int8": np.int8,
    "UInt8": np.uint8,
    "Int16": np.int16,
    "UInt16": np.uint16,
    "Int32": np.int32,
    "UInt32": np.uint32,
    "Int64": np.int64,
    "UInt64": np.uint64,
}


class VtpError(ValueError):
    """A .vtp file this reader refuses (the message says why)."""


def _array(
    el, where: str, *, header: str, compressed: bool, order: str, path
) -> np.ndarray:
    fmt = el.get("format", "ascii")
    typ = el.get("type")
    if typ not in _TYPES:
        raise VtpError(f"{path}: {where}: unknown data type {typ!r}")
    dt = np.dtype(_TYPES[typ]).newbyteorder("<" if order == "LittleEndian" else ">")
    text = (el.text or "").strip()
    if fmt == "ascii":
        return np.array(text.split(), dtype=float).astype(dt)
    if fmt != "binary":
        raise VtpError(
            f"{path}: {where}: unsupported .vtp encoding {fmt!r} (ascii and binary are "
            "read; re-save the file without 'appended' data)"
        )
    t = "".join(text.split())
    hsz = 8 if header == "UInt64" else 4
    hfmt = ("<" if order == "LittleEndian" else ">") + ("Q" if hsz == 8 else "I")
    if not compressed:
        raw = base64.b64decode(t)
        (n,) = struct.unpack(hfmt, raw[:hsz])
        return np.frombuffer(raw[hsz : hsz + n], dtype=dt)
    (nblocks,) = struct.unpack(
        hfmt, base64.b64decode(t[: 4 * ((hsz + 2) // 3) + 4])[:hsz]
    )
    hbytes = hsz * (3 + nblocks)
    hchars = 4 * ((hbytes + 2) // 3)
    sizes = struct.unpack(
        hfmt[0] + hfmt[1] * (3 + nblocks), base64.b64decode(t[:hchars])[:hbytes]
    )
    comp = sizes[3:]
    # VTK encodes the header and the blocks separately (padding after the header);
    # other writers encode them together
    if "=" in t[:hchars]:
        body = base64.b64decode(t[hchars:])
    else:
        body = base64.b64decode(t)[hbytes:]
    out, off = [], 0
    for c in comp:
        try:
            out.append(zlib.decompress(body[off : off + c]))
        except zlib.error as exc:
            raise VtpError(f"{path}: {where}: corrupt zlib block ({exc})") from None
        off += c
    return np.frombuffer(b"".join(out), dtype=dt)


def read_vtp(path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float, triangles (m, 3) int) of a .vtp file."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"mesh file not found: {p}")
    try:
        return _read(p)
    except VtpError:
        raise
    except (
        ValueError,
        LookupError,
        zlib.error,
        struct.error,
        IndexError,
        OverflowError,
        MemoryError,
        TypeError,
    ) as exc:
        raise VtpError(f"{p}: malformed .vtp ({type(exc).__name__}: {exc})") from None


def _read(p: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise VtpError(f"{p}: not an XML file ({exc})") from None
    if root.tag != "VTKFile" or root.get("type") != "PolyData":
        raise VtpError(
            f"{p}: not a VTK PolyData file (VTKFile type={root.get('type')!r})"
        )
    comp = root.get("compressor")
    if comp not in (None, "", "vtkZLibDataCompressor"):
        raise VtpError(f"{p}: unsupported .vtp compressor {comp!r} (zlib is read)")
    kw = {
        "header": root.get("header_type", "UInt32"),
        "compressed": bool(comp),
        "order": root.get("byte_order", "LittleEndian"),
        "path": p,
    }
    verts, tris = [], []
    base = 0
    for piece in root.iter("Piece"):
        pts_el = piece.find("Points/DataArray")
        if pts_el is None:
            raise VtpError(f"{p}: a Piece without Points")
        v = _array(pts_el, "Points", **kw).astype(float).reshape(-1, 3)
        polys = piece.find("Polys")
        if polys is None:
            raise VtpError(f"{p}: no <Polys>: not a surface mesh")
        arrs = {el.get("Name"): el for el in polys.findall("DataArray")}
        if "connectivity" not in arrs or "offsets" not in arrs:
            raise VtpError(f"{p}: <Polys> needs connectivity and offsets arrays")
        conn = _array(arrs["connectivity"], "connectivity", **kw).astype(np.int64)
        offs = _array(arrs["offsets"], "offsets", **kw).astype(np.int64)
        sizes = np.diff(np.r_[0, offs])
        if len(offs) and (np.any(sizes < 0) or offs[-1] > len(conn)):
            raise VtpError(
                f"{p}: <Polys> offsets are not increasing within the connectivity"
            )
        if len(conn) and (conn.min() < 0 or conn.max() >= len(v)):
            raise VtpError(f"{p}: <Polys> refer to points that do not exist")
        starts = np.r_[0, offs[:-1]] if len(offs) else np.empty(0, np.int64)
        # fans of every polygon size at once, then back in the file's order
        parts, keys = [], []
        for m in np.unique(sizes[sizes >= 3]):
            idx = np.flatnonzero(sizes == m)
            s0 = starts[idx]
            for k in range(1, int(m) - 1):
                parts.append(np.c_[conn[s0], conn[s0 + k], conn[s0 + k + 1]] + base)
                keys.append(idx * (int(sizes.max()) + 1) + k)
        if parts:
            order = np.argsort(np.concatenate(keys), kind="stable")
            tris.append(np.concatenate(parts)[order])
        verts.append(v)
        base += len(v)
    if not verts or not tris:
        raise VtpError(f"{p}: no triangles")
    return np.concatenate(verts), np.concatenate(tris).astype(np.int64)


def _encode(a: np.ndarray, compress: bool) -> str:
    raw = np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes()
    if not compress:
        return base64.b64encode(struct.pack("<I", len(raw)) + raw).decode()
    c = zlib.compress(raw)
    head = struct.pack("<4I", 1, len(raw), len(raw), len(c))
    # as VTK writes it: the header and the compressed block base64-encoded separately
    return base64.b64encode(head).decode() + base64.b64encode(c).decode()


def write_vtp(path, vertices, faces, *, encoding: str = "zlib") -> Path:
    """Write a triangle mesh as .vtp: ``encoding`` ``"zlib"`` (binary, compressed, as
    OpenSim's files), ``"binary"`` or ``"ascii"``."""
    v = np.asarray(vertices, np.float32).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if encoding not in ("zlib", "binary", "ascii"):
        raise VtpError(f"unknown .vtp encoding {encoding!r}")
    attrs = {
        "type": "PolyData",
        "version": "1.0",
        "byte_order": "LittleEndian",
        "header_type": "UInt32",
    }
    if encoding == "zlib":
        attrs["compressor"] = "vtkZLibDataCompressor"
    root = ET.Element("VTKFile", attrs)
    piece = ET.SubElement(
        ET.SubElement(root, "PolyData"),
        "Piece",
        NumberOfPoints=str(len(v)),
        NumberOfPolys=str(len(f)),
    )
    fmt = "ascii" if encoding == "ascii" else "binary"

    def arr(parent, name, a, typ, ncomp=None):
        el = ET.SubElement(parent, "DataArray", type=typ, Name=name, format=fmt)
        if ncomp:
            el.set("NumberOfComponents", str(ncomp))
        el.text = (
            " ".join(
                repr(float(x)) if a.dtype.kind == "f" else str(int(x)) for x in a.ravel()
            )
            if fmt == "ascii"
            else _encode(a, encoding == "zlib")
        )

    arr(ET.SubElement(piece, "Points"), "Points", v, "Float32", 3)
    polys = ET.SubElement(piece, "Polys")
    arr(polys, "connectivity", f.ravel(), "Int64")
    arr(polys, "offsets", 3 * np.arange(1, len(f) + 1, dtype=np.int64), "Int64")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(p, encoding="UTF-8", xml_declaration=True)
    return p
