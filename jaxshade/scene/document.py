"""Reading and writing `jaxshade.scene/1` documents (``docs/scene-format.md``).

``load_scene`` = decode JSON, :func:`jaxshade.scene.validate.check_document` (structure), build the
:class:`~jaxshade.scene.Scene` (resolving bump tables),
:func:`jaxshade.scene.validate.validate_scene` (values and geometry), then normalise hole
orientation (clockwise seen from the front; the only repair the format allows). ``scene_to_dict``
writes the canonical document: every required field, optional fields only where they differ from
their defaults, floats as Python ``repr`` (exact round trip), a bump table as the path, rows or
pattern spec it was read from (``Bump.source``). So ``save_scene(load_scene(x))`` reproduces a
canonical ``x`` exactly, and writing a loaded scene twice gives identical bytes. """

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..io.atomic import atomic_write_text
from .model import (
    FORMAT,
    AreaLight,
    Bump,
    Camera,
    DirectionalLight,
    Light,
    LitRegion,
    Material,
    PointLight,
    Polygon,
    Scene,
    SceneObject,
    newell_normal,
)
from .validate import check_document, fail, validate_scene

if TYPE_CHECKING:  # annotations only: strings, never evaluated (__future__)
    from jaxtyping import Float

__all__ = ["load_scene", "scene_from_dict", "scene_to_dict", "save_scene", "dumps", "read_table"]


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------


def load_scene(path_or_dict: str | os.PathLike | dict, *, base_dir: str | None = None) -> Scene:
    """Read and validate a scene.

    Args:
        path_or_dict: a path to a JSON file, or an already decoded document.
        base_dir: folder against which relative bump-table paths are resolved (default: the
            scene file's folder; for a dict, the current directory).

    Returns:
        The validated scene (``source_path`` set for a file).

    Raises:
        SceneError: unreadable file, invalid JSON, or any rule of the format broken; the message
            names the file.
    """
    if isinstance(path_or_dict, dict):
        return scene_from_dict(path_or_dict, base_dir=base_dir)
    path = os.fspath(path_or_dict)
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise fail(path, "", f"cannot read the file: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise fail(path, "", f"not a UTF-8 text file (byte {e.start})") from None
    if not text.strip():
        raise fail(path, "", "the file is empty, not a JSON scene")
    try:
        doc = json.loads(text, object_pairs_hook=_no_duplicate_keys)
    except json.JSONDecodeError as e:
        raise fail(path, "", f"invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    except _DuplicateKey as e:
        raise fail(path, "", f"duplicate key {e.args[0]!r} in a JSON object") from None
    except RecursionError:
        raise fail(path, "", "invalid JSON: nested too deeply") from None
    except ValueError as e:  # an integer of more digits than Python converts (4300)
        raise fail(path, "", f"invalid JSON: {e}") from None
    bd = base_dir if base_dir is not None else os.path.dirname(os.path.abspath(path))
    return scene_from_dict(doc, source=path, base_dir=bd)


class _DuplicateKey(Exception):
    pass


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict:
    # plain json.loads keeps the last of repeated keys, silently hiding a typo or a paste error
    d = dict(pairs)
    if len(d) != len(pairs):
        seen = set()
        for k, _ in pairs:
            if k in seen:
                raise _DuplicateKey(k)
            seen.add(k)
    return d


def scene_from_dict(d: Any, *, source: str = "<dict>", base_dir: str | None = None) -> Scene:
    """Build and validate a scene from a decoded JSON document.

    Args:
        d: the document (anything: a non-dict gives a SceneError).
        source: the name used in error messages and stored as ``Scene.source_path`` (unless it
            is the default ``"<dict>"``).
        base_dir: folder for relative bump-table paths (default: current directory).
    """
    check_document(d, source)
    materials = {
        name: _material(m, source, f"material {name!r} bump", base_dir)
        for name, m in d["materials"].items()
    }
    objects = tuple(
        SceneObject(
            name=o["name"],
            material=o["material"],
            polygons=tuple(_polygon(p) for p in o["polygons"]),
        )
        for o in d["objects"]
    )
    cam = d["camera"]
    scene = Scene(
        name=d["name"],
        ambient=float(d["ambient"]),
        background=float(d["background"]),
        materials=materials,
        objects=objects,
        lights=tuple(_light(light) for light in d["lights"]),
        camera=Camera(
            eye=_arr(cam["eye"]),
            target=_arr(cam["target"]),
            up=_arr(cam["up"]),
            fov_y_deg=float(cam["fov_y_deg"]),
            width=cam["width"],
            height=cam["height"],
        ),
        source_path=None if source == "<dict>" else source,
    )
    validate_scene(scene, source)
    return normalise_holes(scene)


def _arr(v: Any) -> np.ndarray:
    return np.asarray(v, dtype=np.float64)


def _pts(v: list, dim: int) -> np.ndarray:
    return np.asarray(v, dtype=np.float64).reshape(len(v), dim)


def _polygon(p: dict) -> Polygon:
    lit = None
    if "lit" in p:
        lit = tuple(
            LitRegion(
                light=r["light"],
                polygons=tuple(
                    (_pts(lp["vertices"], 3), tuple(_pts(h, 3) for h in lp.get("holes", ())))
                    for lp in r["polygons"]
                ),
            )
            for r in p["lit"]
        )
    return Polygon(
        vertices=_pts(p["vertices"], 3),
        holes=tuple(_pts(h, 3) for h in p.get("holes", ())),
        uv=_pts(p["uv"], 2) if "uv" in p else None,
        holes_uv=tuple(_pts(h, 2) for h in p["holes_uv"]) if "holes_uv" in p else None,
        normals=_pts(p["normals"], 3) if "normals" in p else None,
        two_sided=bool(p.get("two_sided", False)),
        lit=lit,
    )


def _light(light: dict) -> Light:
    if light["type"] == "point":
        return PointLight(position=_arr(light["position"]), intensity=float(light["intensity"]))
    if light["type"] == "area":
        return AreaLight(
            vertices=_pts(light["vertices"], 3),
            radiance=float(light["radiance"]),
            holes=tuple(_pts(h, 3) for h in light.get("holes", [])),
            two_sided=bool(light.get("two_sided", False)),
        )
    return DirectionalLight(
        direction=_arr(light["direction"]), irradiance=float(light["irradiance"])
    )


def _material(m: dict, source: str, where: str, base_dir: str | None) -> Material:
    bump = None
    if "bump" in m:
        b = m["bump"]
        bump = Bump(
            table=read_table(b["table"], source=source, where=where, base_dir=base_dir),
            repeat=(float(b["repeat"][0]), float(b["repeat"][1])),
            scale=float(b["scale"]),
            mode=b["mode"],
            filter=float(b.get("filter", 0.0)),
            source=copy.deepcopy(b["table"]),
        )
    return Material(
        albedo=_arr(m["albedo"]),
        specular=float(m.get("specular", 0.0)),
        shininess=float(m.get("shininess", 1.0)),
        bump=bump,
    )


def read_table(
    spec: Any, *, source: str = "<table>", where: str = "bump", base_dir: str | None = None
) -> Float[np.ndarray, "h w"]:
    """Resolve a bump ``table`` value to an (h, w) float64 array.

    Args:
        spec: a path to a grayscale image (relative to ``base_dir``; read by
            :func:`jaxshade.io.images.read_gray`: PNG 8- or 16-bit or any format scikit-image
            reads, scaled to [0, 1], white = high, row 0 the top row, RGB only with equal
            channels, alpha only fully opaque), an inline list of rows, or
            ``{"pattern": name, ...}`` (delegated to :func:`jaxshade.scene.patterns.from_spec`).

    Raises:
        SceneError: unreadable or non-grayscale image, bad pattern, ragged/empty/non-finite table.
    """
    if isinstance(spec, str):
        table = _read_image_table(spec, source, where, base_dir)
    elif isinstance(spec, dict):
        from . import patterns  # only for scenes with a pattern table (importlib.resources)

        try:
            table = np.asarray(patterns.from_spec(dict(spec)), dtype=np.float64)
        except (ValueError, TypeError) as e:
            raise fail(source, where, f"bad pattern {spec.get('pattern')!r}: {e}") from None
    else:
        try:
            table = np.asarray(spec, dtype=np.float64)
        except (ValueError, TypeError) as e:
            raise fail(source, where, f"table is not a rectangular list of numbers: {e}") from None
    if table.ndim != 2 or table.size == 0:
        raise fail(source, where, f"table must be a non-empty 2-D array, got shape {table.shape}")
    if not np.isfinite(table).all():
        raise fail(source, where, "table has non-finite entries")
    return table


def _read_image_table(rel: str, source: str, where: str, base_dir: str | None) -> np.ndarray:
    """A table image through :func:`jaxshade.io.images.read_gray` (its RGB and alpha rules)."""
    from ..io import images  # only for scenes with a table image

    path = rel if os.path.isabs(rel) else os.path.join(base_dir or os.getcwd(), rel)
    if not os.path.isfile(path):
        raise fail(source, where, f"table image {rel!r} not found (looked at {path})")
    try:
        return images.read_gray(path)
    except (images.ImageError, OSError) as e:
        reason = e if isinstance(e, images.ImageError) else images.Unreadable.of(e)
        raise fail(source, where, f"table image {rel!r} {reason}") from None


def normalise_holes(scene: Scene) -> Scene:
    """Holes clockwise seen from the front (reversed where needed, holes_uv kept aligned)."""

    def fix(p: Polygon) -> Polygon:
        if not p.holes:
            return p
        n = newell_normal(p.vertices)
        holes, huv, changed = list(p.holes), list(p.holes_uv) if p.holes_uv else None, False
        for k, h in enumerate(holes):
            if float(newell_normal(h) @ n) > 0:
                holes[k] = h[::-1].copy()
                if huv is not None:
                    huv[k] = huv[k][::-1].copy()
                changed = True
        if not changed:
            return p
        return dataclasses.replace(
            p, holes=tuple(holes), holes_uv=tuple(huv) if huv is not None else None
        )

    def fix_light(light: Light) -> Light:  # an area light's holes: the same rule
        if not isinstance(light, AreaLight) or not light.holes:
            return light
        ring = fix(Polygon(vertices=light.vertices, holes=light.holes))
        return dataclasses.replace(light, holes=ring.holes)

    objs = tuple(
        dataclasses.replace(o, polygons=tuple(fix(p) for p in o.polygons)) for o in scene.objects
    )
    lights = tuple(fix_light(x) for x in scene.lights)
    return dataclasses.replace(scene, objects=objs, lights=lights)


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------


def _f(x: Any) -> float:
    return float(x)


def _rows(a: Any) -> list:
    return np.asarray(a, dtype=np.float64).tolist()  # tolist gives Python floats (exact repr)


def scene_to_dict(scene: Scene) -> dict:
    """The canonical JSON document of a scene (see the module docstring)."""
    objs = [
        {"name": o.name, "material": o.material, "polygons": [_polygon_dict(p) for p in o.polygons]}
        for o in scene.objects
    ]
    c = scene.camera
    return {
        "format": FORMAT,
        "name": scene.name,
        "ambient": _f(scene.ambient),
        "background": _f(scene.background),
        "materials": {name: _material_dict(m) for name, m in scene.materials.items()},
        "objects": objs,
        "lights": [_light_dict(light) for light in scene.lights],
        "camera": {
            "eye": _rows(c.eye),
            "target": _rows(c.target),
            "up": _rows(c.up),
            "fov_y_deg": _f(c.fov_y_deg),
            "width": int(c.width),
            "height": int(c.height),
        },
    }


def _material_dict(m: Material) -> dict:
    md: dict[str, Any] = {"albedo": _rows(m.albedo)}
    if m.specular != 0.0:
        md["specular"] = _f(m.specular)
    if m.shininess != 1.0:
        md["shininess"] = _f(m.shininess)
    if m.bump is not None:
        b = m.bump
        bd: dict[str, Any] = {
            "table": copy.deepcopy(b.source) if b.source is not None else _rows(b.table),
            "repeat": [_f(b.repeat[0]), _f(b.repeat[1])],
            "scale": _f(b.scale),
            "mode": b.mode,
        }
        if b.filter != 0.0:
            bd["filter"] = _f(b.filter)
        md["bump"] = bd
    return md


def _light_dict(light: Light) -> dict:
    if isinstance(light, PointLight):
        pos, intensity = _rows(light.position), _f(light.intensity)
        return {"type": "point", "position": pos, "intensity": intensity}
    if isinstance(light, AreaLight):
        d = {"type": "area", "vertices": _rows(light.vertices), "radiance": _f(light.radiance)}
        if light.holes:
            d["holes"] = [_rows(h) for h in light.holes]
        if light.two_sided:
            d["two_sided"] = True
        return d
    return {
        "type": "directional",
        "direction": _rows(light.direction),
        "irradiance": _f(light.irradiance),
    }


def _polygon_dict(p: Polygon) -> dict:
    d: dict[str, Any] = {"vertices": _rows(p.vertices)}
    if p.holes:
        d["holes"] = [_rows(h) for h in p.holes]
    if p.uv is not None:
        d["uv"] = _rows(p.uv)
    if p.holes_uv is not None:
        d["holes_uv"] = [_rows(h) for h in p.holes_uv]
    if p.normals is not None:
        d["normals"] = _rows(p.normals)
    if p.two_sided:
        d["two_sided"] = True
    if p.lit is not None:
        d["lit"] = [
            {
                "light": int(r.light),
                "polygons": [
                    {"vertices": _rows(v), **({"holes": [_rows(h) for h in hs]} if hs else {})}
                    for v, hs in r.polygons
                ],
            }
            for r in p.lit
        ]
    return d


def _is_leaf_list(v: Any) -> bool:
    """A list of numbers, or a list of lists of numbers: written on one line."""
    if not isinstance(v, list):
        return False
    return all(
        isinstance(x, int | float)
        or (isinstance(x, list) and all(isinstance(y, int | float) for y in x))
        for x in v
    )


def _encode(v: Any, indent: int, out: list[str]) -> None:
    pad = "  " * indent
    if isinstance(v, dict):
        if not v:
            out.append("{}")
            return
        out.append("{\n")
        items = list(v.items())
        for i, (k, x) in enumerate(items):
            out.append(f"{pad}  {json.dumps(k)}: ")
            _encode(x, indent + 1, out)
            out.append(",\n" if i < len(items) - 1 else "\n")
        out.append(pad + "}")
    elif isinstance(v, list) and v and not _is_leaf_list(v):
        out.append("[\n")
        for i, x in enumerate(v):
            out.append(pad + "  ")
            _encode(x, indent + 1, out)
            out.append(",\n" if i < len(v) - 1 else "\n")
        out.append(pad + "]")
    else:
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"cannot write a non-finite number {v!r} to a scene file")
        # json.dumps writes floats with repr: shortest string that reads back to the same double
        out.append(json.dumps(v, separators=(", ", ": "), allow_nan=False))


def dumps(doc: dict) -> str:
    """Format a scene document: indented objects, number lists on one line, a final newline."""
    out: list[str] = []
    _encode(doc, 0, out)
    return "".join(out) + "\n"


def save_scene(scene: Scene | dict, path: str | os.PathLike) -> None:
    """Write a scene (or a document) to ``path`` atomically (temp file + ``os.replace``)."""
    doc = scene if isinstance(scene, dict) else scene_to_dict(scene)
    atomic_write_text(Path(path), dumps(doc))
