"""Procedural assets: parametric URDFs (open boxes, a drawer cabinet, a hinged book, a ramp, a
socket, a scoop) written once to a temp dir and returned as ``ObjectSpec``s.

Every asset's base frame sits at the centre of its bounding box (``ObjectSpec.extents``), so the
task runtime places it on the table like a primitive. Masses and frictions are ordinary values
(tens to hundreds of grams, friction 0.5-1.0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .cache import write_cached
from .world import ObjectSpec

Vec = tuple[float, float, float]


@dataclass(frozen=True)
class Box:
    """A box geometry: full ``size``, centre ``xyz`` and roll-pitch-yaw ``rpy`` in its link's frame."""

    size: Vec
    xyz: Vec = (0.0, 0.0, 0.0)
    rpy: Vec = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)


@dataclass(frozen=True)
class Hull:
    """A convex polyhedron given by its vertices and (outward, counter-clockwise) faces, in its link's frame."""

    vertices: tuple[Vec, ...]
    faces: tuple[tuple[int, ...], ...]
    rgba: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)

    def obj_path(self) -> str:
        lines = [f"v {x:.6g} {y:.6g} {z:.6g}" for x, y, z in self.vertices]
        lines += ["f " + " ".join(str(i + 1) for i in face) for face in self.faces]
        return _write("hull", "\n".join(lines) + "\n", "obj")


def frustum(bottom: tuple[float, float], top: tuple[float, float], height: float, rgba) -> Hull:
    """A truncated pyramid centred on the origin: ``bottom`` and ``top`` rectangles' full x, y sizes."""
    (bx, by), (tx, ty), h = bottom, top, height / 2
    v = [(-bx / 2, -by / 2, -h), (bx / 2, -by / 2, -h), (bx / 2, by / 2, -h), (-bx / 2, by / 2, -h),
         (-tx / 2, -ty / 2, h), (tx / 2, -ty / 2, h), (tx / 2, ty / 2, h), (-tx / 2, ty / 2, h)]
    f = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    return Hull(tuple(v), tuple(f), rgba)


def wedge(width: float, run: float, rise: float, rgba) -> Hull:
    """A triangular prism centred on its bounding box: the slope rises along +y, full ``width`` in x."""
    w, r, h = width / 2, run / 2, rise / 2
    v = [(-w, -r, -h), (w, -r, -h), (w, r, -h), (-w, r, -h), (-w, r, h), (w, r, h)]
    f = [(0, 3, 2, 1), (0, 1, 5, 4), (3, 4, 5, 2), (0, 4, 3), (1, 2, 5)]
    return Hull(tuple(v), tuple(f), rgba)


def _f(v) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def _link(name: str, boxes: list, mass: float, inertia_size: Vec, spheres=()) -> str:
    sx, sy, sz = inertia_size
    ixx, iyy, izz = (mass * (sy * sy + sz * sz) / 12, mass * (sx * sx + sz * sz) / 12, mass * (sx * sx + sy * sy) / 12)
    parts = [f'<link name="{name}"><inertial><origin xyz="0 0 0"/><mass value="{mass:.6g}"/>'
             f'<inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/></inertial>']
    for b in boxes:
        if isinstance(b, Hull):
            origin = '<origin xyz="0 0 0"/>'
            geom = f'<geometry><mesh filename="{b.obj_path()}" scale="1 1 1"/></geometry>'
        else:
            origin = f'<origin xyz="{_f(b.xyz)}" rpy="{_f(b.rpy)}"/>'
            geom = f'<geometry><box size="{_f(b.size)}"/></geometry>'
        parts.append(f'<visual>{origin}{geom}<material name="m"><color rgba="{_f(b.rgba)}"/></material></visual>')
        parts.append(f'<collision>{origin}{geom}</collision>')
    for radius, xyz, rgba in spheres:
        origin = f'<origin xyz="{_f(xyz)}"/>'
        geom = f'<geometry><sphere radius="{radius:.6g}"/></geometry>'
        parts.append(f'<visual>{origin}{geom}<material name="m"><color rgba="{_f(rgba)}"/></material></visual>')
        parts.append(f'<collision>{origin}{geom}</collision>')
    parts.append("</link>")
    return "".join(parts)


def write_urdf(name: str, text: str) -> str:
    """Write a URDF (once per content) into the temp cache and return its path."""
    return _write(name, text, "urdf")


def _write(name: str, text: str, ext: str) -> str:
    return write_cached(name, text, ext)


def compound(name: str, boxes: list[Box], mass: float, extents: Vec, friction: float = 0.8,
             fixed: bool = False, rgba=None) -> ObjectSpec:
    """A rigid object made of several boxes (positions relative to the bounding box's centre)."""
    text = f'<?xml version="1.0"?><robot name="{name}">{_link("base", boxes, mass, extents)}</robot>'
    return ObjectSpec(name, "urdf", extents, rgba, mass=mass, friction=friction, urdf=write_urdf(name, text),
                      fixed=fixed, extents=tuple(extents))


# --- open boxes: bins, cups, covers -------------------------------------------------------------------
def open_box(name: str, inner: tuple[float, float], height: float, wall: float = 0.006, floor: float = 0.006,
             rgba=(0.3, 0.55, 0.85, 1.0), mass: float = 0.25, friction: float = 0.8, upside_down: bool = False,
             fixed: bool = False, open_side: str | None = None) -> ObjectSpec:
    """A box open at the top (a bin or cup); ``upside_down`` puts the opening at the bottom (a cover).

    ``open_side`` ("+x", "-x", "+y" or "-y") leaves out that wall too (a scoop or a dust pan).
    """
    boxes = open_box_parts(inner, height, wall, floor, rgba, upside_down, open_side)
    return compound(name, boxes, mass, (inner[0] + 2 * wall, inner[1] + 2 * wall, height), friction, fixed)


def open_box_parts(inner: tuple[float, float], height: float, wall: float, floor: float, rgba,
                   upside_down: bool = False, open_side: str | None = None, dx: float = 0.0) -> list[Box]:
    """The floor and walls of an open box, centred at (dx, 0, 0): shared by ``open_box`` and ``handled_cup``."""
    ix, iy = inner
    ox, oy = ix + 2 * wall, iy + 2 * wall
    fz = (height - floor) / 2 * (1 if upside_down else -1)
    wz = (floor / 2) * (-1 if upside_down else 1)
    wh = height - floor
    walls = {"-x": Box((wall, oy, wh), (dx - (ix + wall) / 2, 0, wz), rgba=rgba),
             "+x": Box((wall, oy, wh), (dx + (ix + wall) / 2, 0, wz), rgba=rgba),
             "-y": Box((ix, wall, wh), (dx, -(iy + wall) / 2, wz), rgba=rgba),
             "+y": Box((ix, wall, wh), (dx, (iy + wall) / 2, wz), rgba=rgba)}
    return [Box((ox, oy, floor), (dx, 0, fz), rgba=rgba)] + [w for k, w in walls.items() if k != open_side]


def handled_cup(name: str, inner: tuple[float, float] = (0.06, 0.06), height: float = 0.03, wall: float = 0.004,
                floor: float = 0.004, handle: tuple[float, float, float] = (0.1, 0.02, 0.012),
                rgba=(0.85, 0.35, 0.3, 1.0), mass: float = 0.12, friction: float = 0.6) -> ObjectSpec:
    """A shallow cup with a straight handle (length, width, thickness) sticking out of its -x wall, its top
    flush with the rim: held by the handle's end, the space above the cup stays free (a ball tossed
    out of it does not hit the hand). The cup's centre is ``handle[0] / 2`` along +x from the base frame
    (the bounding box's centre)."""
    ox, oy = inner[0] + 2 * wall, inner[1] + 2 * wall
    hl, hw, ht = handle
    dx = hl / 2  # the cup's centre in the bounding box's frame
    boxes = open_box_parts(inner, height, wall, floor, rgba, dx=dx)
    boxes.append(Box((hl, hw, ht), (dx - ox / 2 - hl / 2, 0, height / 2 - ht / 2), rgba=rgba))
    return compound(name, boxes, mass, (ox + hl, oy, height), friction)


def socket(name: str = "socket", outer: Vec = (0.08, 0.08, 0.05), hole: float = 0.03, depth: float = 0.04,
           rgba=(0.85, 0.85, 0.8, 1.0), mass: float = 0.6, friction: float = 0.8) -> ObjectSpec:
    """A block with a square ``hole`` (side, depth) in the middle of its top face."""
    ox, oy, oz = outer
    side_x, side_y = (ox - hole) / 2, (oy - hole) / 2
    base_h = oz - depth
    zc = base_h / 2  # the walls' centre height above the base frame's centre
    boxes = [Box((ox, oy, base_h), (0, 0, -oz / 2 + base_h / 2), rgba=rgba),
             Box((side_x, oy, depth), (-(hole + side_x) / 2, 0, zc), rgba=rgba),
             Box((side_x, oy, depth), ((hole + side_x) / 2, 0, zc), rgba=rgba),
             Box((hole, side_y, depth), (0, -(hole + side_y) / 2, zc), rgba=rgba),
             Box((hole, side_y, depth), (0, (hole + side_y) / 2, zc), rgba=rgba)]
    return compound(name, boxes, mass, outer, friction)


def scoop(name: str = "scoop", inner: tuple[float, float] = (0.07, 0.06), height: float = 0.03, wall: float = 0.005,
          floor: float = 0.004, lip: float = 0.025, rgba=(0.3, 0.6, 0.8, 1.0), mass: float = 0.1,
          friction: float = 0.5) -> ObjectSpec:
    """A scoop: a box open at the top and at -x, whose floor runs out at -x into a wedge ``lip`` that
    thins from the floor's thickness to an edge on the table (it slides under small things)."""
    ix, iy = inner
    ox, oy = ix + wall + lip, iy + 2 * wall
    x0, z0 = -ox / 2, -height / 2  # the lip's edge; the bottom
    lip_hull = Hull(((x0, -oy / 2, z0), (x0 + lip, -oy / 2, z0), (x0 + lip, oy / 2, z0), (x0, oy / 2, z0),
                     (x0 + lip, -oy / 2, z0 + floor), (x0 + lip, oy / 2, z0 + floor)),
                    ((0, 3, 2, 1), (0, 1, 4), (3, 5, 2), (1, 2, 5, 4), (0, 4, 5, 3)), rgba)
    fx0, wz, wh = x0 + lip, z0 + floor + (height - floor) / 2, height - floor
    boxes = [lip_hull, Box((ix + wall, oy, floor), (fx0 + (ix + wall) / 2, 0, z0 + floor / 2), rgba=rgba),
             Box((wall, oy, wh), (ox / 2 - wall / 2, 0, wz), rgba=rgba),
             Box((ix, wall, wh), (fx0 + ix / 2, -(iy + wall) / 2, wz), rgba=rgba),
             Box((ix, wall, wh), (fx0 + ix / 2, (iy + wall) / 2, wz), rgba=rgba)]
    return compound(name, boxes, mass, (ox, oy, height), friction)


def rail(name: str = "rail", length: float = 0.14, bar: tuple[float, float] = (0.02, 0.025), clearance: float = 0.0065,
         rgba=(0.5, 0.5, 0.55, 1.0), friction: float = 0.3) -> ObjectSpec:
    """A fixed bar along y held ``clearance`` above the table by a post at each end (a thin lip fits under it)."""
    bx, bz = bar
    h = clearance + bz
    boxes = [Box((bx, length, bz), (0, 0, h / 2 - bz / 2), rgba=rgba),
             Box((bx, 0.01, clearance), (0, -(length - 0.01) / 2, -h / 2 + clearance / 2), rgba=rgba),
             Box((bx, 0.01, clearance), (0, (length - 0.01) / 2, -h / 2 + clearance / 2), rgba=rgba)]
    return compound(name, boxes, 1.0, (bx, length, h), friction, fixed=True)


# --- a ramp (a fixed wedge) and a stage with bevelled edges ---------------------------------------
def ramp(name: str, run: float = 0.26, width: float = 0.14, angle_deg: float = 15.0,
         rgba=(0.7, 0.55, 0.35, 1.0), friction: float = 0.6) -> ObjectSpec:
    """A fixed wedge whose slope rises along +y from the table (at y = -run/2) to ``run * tan(angle)``."""
    rise = run * math.tan(math.radians(angle_deg))
    return compound(name, [wedge(width, run, rise, rgba)], 2.0, (width, run, rise), friction, fixed=True)


def ramp_surface_z(spec: ObjectSpec, y_rel: float) -> float:
    """Height above the table of a ramp's slope at ``y_rel`` (along its run, from its centre)."""
    _, run, rise = spec.extents
    return float(min(max((y_rel + run / 2) / run, 0.0), 1.0) * rise)


def bevelled_platform(name: str, top: tuple[float, float] = (0.12, 0.12), height: float = 0.012,
                      bevel: float = 0.04, rgba=(0.3, 0.45, 0.75, 1.0), mass: float = 1.0,
                      friction: float = 0.8) -> ObjectSpec:
    """A low flat stage whose four edges slope down to the table (so a pushed object can slide up)."""
    tx, ty = top
    hull = frustum((tx + 2 * bevel, ty + 2 * bevel), top, height, rgba)
    return compound(name, [hull], mass, (tx + 2 * bevel, ty + 2 * bevel, height), friction)


# --- articulated: a drawer cabinet and a hinged book --------------------------------------------
def _robot(name: str, links: list[str], joints: list[str]) -> str:
    return f'<?xml version="1.0"?><robot name="{name}">{"".join(links)}{"".join(joints)}</robot>'


def drawer_cabinet(name: str = "cabinet", outer: Vec = (0.16, 0.18, 0.1), wall: float = 0.008, travel: float = 0.12,
                   rgba=(0.6, 0.45, 0.3, 1.0), drawer_rgba=(0.85, 0.7, 0.45, 1.0), drawer_mass: float = 0.3,
                   friction: float = 0.8, joint_friction: float = 0.6, handle_gap: float = 0.035,
                   handle_width: float = 0.1) -> ObjectSpec:
    """A fixed cabinet open towards +x with a drawer on a prismatic joint (0 closed .. ``travel`` open).

    The drawer front carries a bar handle standing ``handle_gap`` off it on two posts ``handle_width``
    apart (closed fingers hook behind it). Joint 0 is the drawer's slide along +x. The bounding box
    (``extents``) is the closed cabinet without its handle.
    """
    ox, oy, oz = outer
    ix, iy, iz = ox - wall, oy - 2 * wall, oz - 2 * wall
    shell = [Box((ox, oy, wall), (0, 0, -(oz - wall) / 2), rgba=rgba), Box((ox, oy, wall), (0, 0, (oz - wall) / 2), rgba=rgba),
             Box((ox, wall, oz), (0, -(oy - wall) / 2, 0), rgba=rgba), Box((ox, wall, oz), (0, (oy - wall) / 2, 0), rgba=rgba),
             Box((wall, oy, oz), (-(ox - wall) / 2, 0, 0), rgba=rgba)]
    # drawer (in its link frame, origin at the cabinet's centre when closed)
    dx, dy, dz = ix - 0.004, iy - 0.006, iz - 0.006
    t = 0.006
    front_x = ox / 2  # the drawer's front face sits flush with the cabinet's open side
    drawer = [Box((dx, dy, t), (front_x - t - dx / 2 + t / 2, 0, -dz / 2 + t / 2), rgba=drawer_rgba),
              Box((t, dy, dz), (front_x - dx + t / 2, 0, 0), rgba=drawer_rgba),
              Box((dx, t, dz * 0.8), (front_x - dx / 2, -(dy - t) / 2, -dz * 0.1), rgba=drawer_rgba),
              Box((dx, t, dz * 0.8), (front_x - dx / 2, (dy - t) / 2, -dz * 0.1), rgba=drawer_rgba),
              Box((t, oy - 0.004, oz - 0.004), (front_x + t / 2, 0, 0), rgba=drawer_rgba)]
    hz = 0.0
    bar = 0.012
    hy = handle_width / 2
    drawer += [Box((handle_gap, 0.012, 0.012), (front_x + t + handle_gap / 2, -hy, hz), rgba=(0.2, 0.2, 0.2, 1.0)),
               Box((handle_gap, 0.012, 0.012), (front_x + t + handle_gap / 2, hy, hz), rgba=(0.2, 0.2, 0.2, 1.0)),
               Box((bar, 2 * hy + 0.012, bar), (front_x + t + handle_gap + bar / 2, 0, hz), rgba=(0.2, 0.2, 0.2, 1.0))]
    links = [_link("cabinet", shell, 5.0, outer), _link("drawer", drawer, drawer_mass, (dx, dy, dz))]
    joints = [f'<joint name="slide" type="prismatic"><parent link="cabinet"/><child link="drawer"/>'
              f'<origin xyz="0 0 0"/><axis xyz="1 0 0"/>'
              f'<limit lower="0" upper="{travel:.6g}" effort="100" velocity="1"/><dynamics damping="1.0"/></joint>']
    text = _robot(name, links, joints)
    return ObjectSpec(name, "urdf", outer, None, mass=5.0, friction=friction, urdf=write_urdf(name, text), fixed=True,
                      extents=outer, joint_friction=joint_friction)


def book(name: str = "book", cover: tuple[float, float] = (0.1, 0.14), thickness: float = 0.012,
         rgba=(0.55, 0.15, 0.15, 1.0), page_rgba=(0.95, 0.93, 0.85, 1.0), back_mass: float = 0.3,
         leaf_mass: float = 0.1, joint_friction: float = 0.02, knob: float = 0.009,
         knob_height: float = 0.024, knob_under: bool = False) -> ObjectSpec:
    """An open book lying flat: a back half (the base, at -x of the spine) and a front half (the leaf,
    at +x) on a hinge along the spine.

    Joint 0 is the hinge angle: 0 = open flat, pi - 0.05 = closed onto the back half. The leaf
    carries a ball knob of radius ``knob`` on a post ``knob_height`` above its surface near its outer
    edge (a finger pinch can turn the leaf by it); the knob keeps the closed book about 0.3 rad open.
    ``knob_under`` puts the knob on the leaf's outer face instead (on top when the book is closed;
    the open leaf then rests on it, about 0.35 rad up).
    The base frame is at the spine, at mid-thickness; ``extents`` cover the open book.
    """
    cx, cy = cover
    base = [Box((cx, cy, thickness), (-cx / 2, 0, 0), rgba=rgba),
            Box((cx - 0.01, cy - 0.01, 0.002), (-cx / 2, 0, thickness / 2 + 0.001), rgba=page_rgba)]
    z = -thickness / 2  # the leaf's frame is the hinge, on the top surface at the spine
    kz, ks = (-thickness, -1.0) if knob_under else (0.0, 1.0)  # the knob's post starts at this face, going this way
    leaf = [Box((cx, cy, thickness), (cx / 2, 0, z), rgba=rgba),
            Box((cx - 0.01, cy - 0.01, 0.002), (cx / 2, 0, z + thickness / 2 + 0.001), rgba=page_rgba)]
    links = [_link("back", base, back_mass, (cx, cy, thickness)),
             _link("front", leaf + [Box((0.006, 0.006, knob_height), (cx - 0.008, 0, kz + ks * knob_height / 2), rgba=(0.9, 0.8, 0.2, 1.0))],
                   leaf_mass, (cx, cy, thickness), spheres=[(knob, (cx - 0.008, 0, kz + ks * knob_height), (0.9, 0.8, 0.2, 1.0))])]
    joints = [f'<joint name="hinge" type="revolute"><parent link="back"/><child link="front"/>'
              f'<origin xyz="0 0 {thickness / 2:.6g}"/><axis xyz="0 -1 0"/>'
              f'<limit lower="0" upper="{math.pi - 0.05:.6g}" effort="10" velocity="10"/><dynamics damping="0.01"/></joint>']
    text = _robot(name, links, joints)
    return ObjectSpec(name, "urdf", (2 * cx, cy, thickness), None, mass=back_mass + leaf_mass, friction=0.8,
                      urdf=write_urdf(name, text), extents=(2 * cx, cy, thickness), joint_friction=joint_friction)


def book_knob(spec: ObjectSpec, angle: float, knob_height: float = 0.024,
              knob_under: bool = False) -> tuple[float, float, float]:
    """Position of the knob's centre relative to the book's base frame at hinge angle ``angle``."""
    cx, _, t = spec.extents[0] / 2, spec.extents[1], spec.extents[2]
    x = cx - 0.008  # in the hinge frame (at the spine, on the top surface)
    z = -t - knob_height if knob_under else knob_height
    c, s_ = math.cos(angle), math.sin(angle)
    return (x * c - z * s_, 0.0, t / 2 + x * s_ + z * c)
