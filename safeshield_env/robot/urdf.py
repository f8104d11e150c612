"""URDF files parsed (``xml.etree``) into links, joints and a serial kinematic chain.

Only what the robot model needs is read: joint type, origin (``xyz``/``rpy``), axis, position and
velocity limits; each link's ``<collision>`` geometry (mesh file + scale, box, cylinder, sphere)
with its origin. Mesh paths (``package://meshes/...`` or relative) are resolved against the
URDF's folder. Malformed input raises ``UrdfError`` naming the file and the element.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from safeshield_env.errors import SafeShieldError

GeometryKind = Literal["mesh", "box", "cylinder", "sphere"]
#: Joint types the chain can move about (``continuous`` is a revolute joint without limits).
REVOLUTE = ("revolute", "continuous")
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


class UrdfError(SafeShieldError):
    """A URDF or mesh file that is missing or malformed; the message names file and element."""


@dataclass(frozen=True, eq=False)
class Geometry:
    """One ``<collision>`` shape of a link.

    Attributes
    ----------
    kind : {"mesh", "box", "cylinder", "sphere"}
        The URDF geometry element.
    origin : ndarray, shape (4, 4)
        Pose of the shape in its link's frame.
    filename : Path or None
        Resolved mesh file (``mesh`` only).
    scale : ndarray, shape (3,)
        Mesh scale (ones for other kinds).
    size : ndarray, shape (3,)
        Box edge lengths (``box``); zeros for other kinds.
    radius, length : float
        Cylinder radius and length (along the shape's z), sphere radius; 0 where unused.
    """

    kind: GeometryKind
    origin: np.ndarray
    filename: Path | None = None
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    size: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 0.0
    length: float = 0.0


@dataclass(frozen=True, eq=False)
class Link:
    """A URDF link: its name and collision shapes (possibly none)."""

    name: str
    collisions: tuple[Geometry, ...]


@dataclass(frozen=True, eq=False)
class Joint:
    """A URDF joint.

    Attributes
    ----------
    name, kind, parent, child : str
        Joint name, type (one of ``JOINT_TYPES``), parent and child link names.
    origin : ndarray, shape (4, 4)
        Child frame in the parent frame at joint value 0.
    axis : ndarray, shape (3,)
        Unit axis in the child (joint) frame; ``(1, 0, 0)`` when absent, as URDF specifies.
    lower, upper : float
        Position limits (``-inf``/``inf`` for ``continuous`` and fixed joints).
    velocity : float
        Velocity limit (rad/s or m/s; ``inf`` when absent).
    """

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float = -math.inf
    upper: float = math.inf
    velocity: float = math.inf


@dataclass(frozen=True, eq=False)
class Urdf:
    """A parsed URDF: ``links`` by name, ``joints`` in file order, and the root link."""

    path: Path
    name: str
    links: dict[str, Link]
    joints: tuple[Joint, ...]

    @property
    def root(self) -> str:
        """The one link that is no joint's child."""
        children = {j.child for j in self.joints}
        return next(n for n in self.links if n not in children)

    def joint_to(self, link: str) -> Joint | None:
        """The joint whose child is ``link`` (None for the root)."""
        return next((j for j in self.joints if j.child == link), None)


@dataclass(frozen=True, eq=False)
class Chain:
    """The serial chain from the URDF's root link to an end-effector link.

    Frames are numbered ``0`` (the root link) and ``i + 1`` (the child frame of the ``i``-th
    movable joint on the path, at that joint's value). Fixed joints, and joints frozen at a value,
    are folded into the constant transforms.

    Attributes
    ----------
    urdf : Urdf
        The source.
    ee_link : str
        End-effector link name.
    joints : tuple of Joint
        The movable (revolute) joints from the root to the EE, in order.
    origins : ndarray, shape (n, 4, 4)
        Frame of joint ``i`` (at value 0) in frame ``i`` (the frame before it).
    axes : ndarray, shape (n, 3)
        Unit joint axes in their own frames (``i + 1``).
    lower, upper, velocity : ndarray, shape (n,)
        Position and velocity limits of the movable joints.
    ee_frame : int
        Frame the EE link is attached to (``n`` for a serial arm ending at the EE).
    ee_offset : ndarray, shape (4, 4)
        EE link frame in frame ``ee_frame``.
    attached : dict of str to (int, ndarray (4, 4))
        Every link that moves rigidly with a chain frame: frame index and the link frame's pose
        in it (the chain's own links included, with the identity for a joint's child).
    """

    urdf: Urdf
    ee_link: str
    joints: tuple[Joint, ...]
    origins: np.ndarray
    axes: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    ee_frame: int
    ee_offset: np.ndarray
    attached: dict[str, tuple[int, np.ndarray]]

    @property
    def dof(self) -> int:
        """Number of movable joints."""
        return len(self.joints)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The 4x4 homogeneous transform of a rotation and a translation."""
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def joint_motion(joint: Joint, value: float) -> np.ndarray:
    """Child frame in the joint frame at ``value`` (the part of the joint after its origin)."""
    if joint.kind in REVOLUTE:
        return transform(axis_angle_matrix(joint.axis, value), np.zeros(3))
    if joint.kind == "prismatic":
        return transform(np.eye(3), joint.axis * value)
    return np.eye(4)


class _Reader:
    """Element readers that name the file and the element in their errors."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, where: str, what: str) -> UrdfError:
        return UrdfError(f"{self.path}: {where}: {what}")

    def floats(self, el: ET.Element | None, attr: str, n: int, default: str, where: str):
        if el is None:
            text = default
        else:
            text = el.get(attr, default)
            where = f"{where} <{el.tag} {attr}={text!r}>"
        try:
            vals = [float(s) for s in text.split()]
        except ValueError:
            raise self.fail(where, f"{attr} must be {n} numbers, got {text!r}") from None
        if len(vals) != n or not all(math.isfinite(v) for v in vals):
            raise self.fail(where, f"{attr} must be {n} finite numbers, got {text!r}")
        return np.array(vals)

    def number(self, el: ET.Element, attr: str, where: str, default: float | None = None):
        text = el.get(attr)
        if text is None:
            if default is None:
                raise self.fail(where, f"<{el.tag}> lacks the attribute {attr!r}")
            return default
        try:
            return float(text)
        except ValueError:
            raise self.fail(where, f"<{el.tag} {attr}={text!r}> is not a number") from None

    def origin(self, parent: ET.Element, where: str) -> np.ndarray:
        el = parent.find("origin")
        xyz = self.floats(el, "xyz", 3, "0 0 0", where)
        rpy = self.floats(el, "rpy", 3, "0 0 0", where)
        return transform(rpy_matrix(*rpy), xyz)

    def name(self, el: ET.Element, what: str) -> str:
        name = el.get("name")
        if not name:
            raise self.fail(f"a <{what}>", "has no name attribute")
        return name

    def geometry(self, link: str, col: ET.Element, k: int) -> Geometry:
        where = f"link {link!r} <collision> #{k}"
        origin = self.origin(col, where)
        geo = col.find("geometry")
        shapes = [] if geo is None else list(geo)
        if len(shapes) != 1:
            raise self.fail(where, "<geometry> must hold exactly one shape element")
        shape = shapes[0]
        if shape.tag == "mesh":
            fname = shape.get("filename")
            if not fname:
                raise self.fail(where, "<mesh> has no filename")
            path = self.mesh_path(fname)
            if not path.is_file():
                raise self.fail(where, f"mesh file {fname!r} not found (looked at {path})")
            scale = self.floats(shape, "scale", 3, "1 1 1", where)
            return Geometry("mesh", origin, filename=path, scale=scale)
        if shape.tag == "box":
            size = self.floats(shape, "size", 3, "", where)
            return Geometry("box", origin, size=size)
        if shape.tag == "cylinder":
            r = self.number(shape, "radius", where)
            length = self.number(shape, "length", where)
            return Geometry("cylinder", origin, radius=r, length=length)
        if shape.tag == "sphere":
            return Geometry("sphere", origin, radius=self.number(shape, "radius", where))
        raise self.fail(where, f"unknown geometry <{shape.tag}>")

    def mesh_path(self, fname: str) -> Path:
        # package://<pkg>/... is resolved against the URDF's folder, as pybullet does
        rel = fname.split("://", 1)[1] if "://" in fname else fname
        return (self.path.parent / rel).resolve()

    def joint(self, el: ET.Element, links: Mapping[str, Link]) -> Joint:
        name = self.name(el, "joint")
        where = f"joint {name!r}"
        kind = el.get("type", "")
        if kind not in JOINT_TYPES:
            raise self.fail(where, f"type must be one of {list(JOINT_TYPES)}, got {kind!r}")
        ends = []
        for tag in ("parent", "child"):
            sub = el.find(tag)
            link = None if sub is None else sub.get("link")
            if link is None:
                raise self.fail(where, f"<{tag} link=...> is missing")
            if link not in links:
                raise self.fail(where, f"<{tag} link={link!r}> names no link of the file")
            ends.append(link)
        axis = self.floats(el.find("axis"), "xyz", 3, "1 0 0", where)
        lower, upper, velocity = -math.inf, math.inf, math.inf
        if kind in ("revolute", "prismatic"):
            lim = el.find("limit")
            if lim is None:
                raise self.fail(where, f"a {kind} joint needs a <limit> element")
            lower = self.number(lim, "lower", where, 0.0)
            upper = self.number(lim, "upper", where, 0.0)
            if not lower <= upper:
                raise self.fail(where, f"<limit> lower {lower} > upper {upper}")
        lim = el.find("limit")
        if lim is not None and kind != "fixed":
            velocity = self.number(lim, "velocity", where, math.inf)
            if not velocity > 0:
                raise self.fail(where, f"<limit velocity={velocity}> must be > 0")
        if kind != "fixed":
            norm = float(np.linalg.norm(axis))
            if norm < 1e-9:
                raise self.fail(where, f"<axis xyz> must be non-zero, got {axis.tolist()}")
            axis = axis / norm
        return Joint(name, kind, ends[0], ends[1], self.origin(el, where), axis, lower, upper,
                     velocity)  # fmt: skip


def parse_urdf(path: str | Path) -> Urdf:
    """Read a URDF file.

    Parameters
    ----------
    path : str or Path
        The ``.urdf`` file.

    Returns
    -------
    Urdf

    Raises
    ------
    UrdfError
        Missing or unreadable file, invalid XML, or an element with missing/invalid attributes,
        unknown links, missing mesh files, or a link graph that is not one tree.
    """
    path = Path(path)
    r = _Reader(path)
    try:
        root = ET.parse(path).getroot()
    except OSError as exc:
        raise UrdfError(f"cannot read URDF {path}: {exc.strerror}") from None
    except ET.ParseError as exc:
        raise UrdfError(f"{path} is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise r.fail("root element", f"must be <robot>, got <{root.tag}>")
    links: dict[str, Link] = {}
    for el in root.findall("link"):
        name = r.name(el, "link")
        if name in links:
            raise r.fail(f"link {name!r}", "defined twice")
        cols = tuple(r.geometry(name, c, k) for k, c in enumerate(el.findall("collision")))
        links[name] = Link(name, cols)
    if not links:
        raise r.fail("<robot>", "has no <link>")
    joints = tuple(r.joint(el, links) for el in root.findall("joint"))
    seen: dict[str, str] = {}
    for j in joints:
        if j.child in seen:
            raise r.fail(f"joint {j.name!r}", f"link {j.child!r} is already the child of "
                         f"joint {seen[j.child]!r}")  # fmt: skip
        seen[j.child] = j.name
    roots = [n for n in links if n not in seen]
    if len(roots) != 1:
        raise r.fail("<robot>", f"links must form one tree; links without a parent: {roots}")
    urdf = Urdf(path, root.get("name", ""), links, joints)
    for name in links:  # every link reaches the root (no cycles)
        _path_to_root(urdf, name)
    return urdf


def _path_to_root(urdf: Urdf, link: str) -> list[Joint]:
    """Joints from the root down to ``link``."""
    out: list[Joint] = []
    while (j := urdf.joint_to(link)) is not None:
        out.append(j)
        link = j.parent
        if len(out) > len(urdf.joints):
            raise UrdfError(f"{urdf.path}: joint {j.name!r}: the joints form a cycle")
    return out[::-1]


def serial_chain(urdf: Urdf, ee_link: str, frozen: Mapping[str, float] | None = None) -> Chain:
    """The kinematic chain from the root link to ``ee_link``.

    Parameters
    ----------
    urdf : Urdf
        Parsed file.
    ee_link : str
        End-effector link name.
    frozen : mapping of str to float, optional
        Joints held at a fixed value (the Panda's finger joints at 0): treated as fixed joints.

    Raises
    ------
    UrdfError
        Unknown EE link or frozen joint name; a non-revolute joint on the path to the EE that
        is not frozen; a link off the path that a movable, non-frozen joint moves.
    """
    frozen = dict(frozen or {})
    names = {j.name for j in urdf.joints}
    if ee_link not in urdf.links:
        raise UrdfError(f"{urdf.path}: EE link {ee_link!r} not found; links: {list(urdf.links)}")
    if unknown := sorted(set(frozen) - names):
        raise UrdfError(f"{urdf.path}: frozen joints {unknown} not found; joints: {sorted(names)}")

    def movable(j: Joint) -> bool:
        return j.kind != "fixed" and j.name not in frozen

    def fixed_part(j: Joint) -> np.ndarray:
        return j.origin @ joint_motion(j, frozen.get(j.name, 0.0))

    path = _path_to_root(urdf, ee_link)
    moving = [j for j in path if movable(j)]
    for j in moving:
        if j.kind not in REVOLUTE:
            raise UrdfError(f"{urdf.path}: joint {j.name!r}: type {j.kind!r} is not supported "
                            "on the chain; freeze it")  # fmt: skip
    origins, acc = [], np.eye(4)
    for j in path:
        if movable(j):
            origins.append(acc @ j.origin)
            acc = np.eye(4)
        else:
            acc = acc @ fixed_part(j)
    frame_of = {j.child: i + 1 for i, j in enumerate(moving)}
    attached: dict[str, tuple[int, np.ndarray]] = {}
    for name in urdf.links:
        pose = np.eye(4)
        link = name
        while link not in frame_of and (j := urdf.joint_to(link)) is not None:
            if movable(j):
                raise UrdfError(f"{urdf.path}: joint {j.name!r} moves link {name!r}, which is "
                                f"off the chain to {ee_link!r}; freeze it")  # fmt: skip
            pose = fixed_part(j) @ pose
            link = j.parent
        attached[name] = (frame_of.get(link, 0), pose)
    ee_frame, ee_offset = attached[ee_link]
    return Chain(
        urdf=urdf,
        ee_link=ee_link,
        joints=tuple(moving),
        origins=np.array(origins).reshape(-1, 4, 4),
        axes=np.array([j.axis for j in moving]).reshape(-1, 3),
        lower=np.array([j.lower for j in moving]),
        upper=np.array([j.upper for j in moving]),
        velocity=np.array([j.velocity for j in moving]),
        ee_frame=ee_frame,
        ee_offset=ee_offset,
        attached=attached,
    )
