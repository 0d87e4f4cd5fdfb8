#!/usr/bin/env python3
"""Interop test: do outside tools read art's object folders as we mean them?

For every object folder (one holding parts.json, object.urdf, meshes/,
object.glb; see shared/FORMATS.md) this checks:

  parts        parts.json is readable and self-consistent
  urdf         object.urdf follows the contract (links, joints, origins,
               axes, limits, mesh references, inertials) -- plain XML
  obj          trimesh loads every meshes/*.obj (process=False); `art pose`
               at rest (explicit --values=0,...; --state 0 only when there
               is no movable part) returns exactly the stored vertices, in
               the stored order
  mesh-volume  reconstructions only (folders with mesh_report.json): trimesh
               loads every meshes/part_K.obj (process=True), merges vertices
               across texture seams (merge_vertices(merge_tex=True,
               merge_norm=True); the baked texture gives every triangle its
               own vertices) and must report is_volume for every mesh that
               art's mesh_report.json counts as closed (0 boundary, 0
               non-manifold, 0 inconsistent edges: marching cubes closes a
               part where its box cuts it); open meshes are only reported
  glb          trimesh loads object.glb (force='scene'); one node per part,
               named as in parts.json; node translation = pivot; the GLB
               vertices (Y-up, converted back to Z-up) equal the OBJs, and
               moving each part node along its axis (and the optional
               animation at its first/last key) reproduces `art pose`
  gltf-validator  Khronos glTF-Validator: 0 errors on object.glb
  mujoco       MjModel.from_xml_path(object.urdf) as it is: one body per
               link (base not fused), one joint per movable part with the
               right type/axis/range; posed mesh vertices = `art pose`
  viewer-pose  `art view`'s pose function (crates/art-view/web/pose.js, run
               under Node on the rest-state OBJ vertices) = MuJoCo's posed
               mesh vertices, at the same joint values
  pybullet     loadURDF(DIRECT, useFixedBase=True) as it is; joints; posed
               visual and collision vertices = `art pose`
  yourdfpy     URDF.load with meshes; joints; posed visual and collision
               scene vertices = `art pose`
  source       (imported assets, gt/source.json) yourdfpy poses the source
               URDF at the matching joint values; its visual vertices, mapped
               by object_from_source, = `art pose` of the ground truth

Static parts besides the base: FORMATS.md says "only part 0 is static", and
that holds for every category but one: pre-training objects (parts.json
top-level "category": "static") are several rigid pieces, every part
"motion": "static", and object.urdf joins each non-base link to `base` with
a `type="fixed"` joint `joint_K`. For those objects (and only those) the
checks expect exactly that: one fixed joint per non-base static part; MuJoCo
(fusestatic="false") keeps every link its own body, child of `base`, with no
MuJoCo joint (fixed URDF joints make none); PyBullet's getNumJoints counts
the fixed joints (JOINT_FIXED); yourdfpy lists them in joint_map but not in
actuated_joint_names. In any other category a static non-base part fails
the parts check.

Posed geometry is compared at the rest pose plus N random joint
configurations (seeded; each value uniform within the part's limits) as point
sets: for every art vertex the distance to the nearest simulator vertex and
vice versa (simulators may dedupe or reorder vertices); the max must be below
--tol (default 1e-5, object units), times the object's extent where it
reaches beyond 1 (a reconstruction written in a capture's frame, `art
reconstruct --frame capture`, may sit at ±100 and be 10 wide: float32
vertices are exact to a relative 6e-8 there, not an absolute one).

How each tool's posed vertices are obtained:

  MuJoCo    model.mesh_vert of every mesh geom (MuJoCo moves mesh vertices
            into the mesh's inertial frame when compiling), mapped to world
            with data.geom_xpos / data.geom_xmat after mj_forward.
  PyBullet  visual: getVisualShapeData gives the mesh file and the visual
            frame relative to the URDF link frame; vertices of that file
            (read by trimesh) mapped with getLinkState's worldLinkFrame
            (for the base: base pose times the inverse local inertial frame).
            collision: getMeshData(body, link) returns PyBullet's own
            collision vertices in the link's inertial (centre-of-mass)
            frame, mapped with getLinkState's linkWorldPosition/Orientation
            (base: getBasePositionAndOrientation). PyBullet turns a URDF
            mesh collision into the convex hull of its vertices. Our parts
            are mostly concave (a door with a handle, a drawer tray), so
            most of our vertices are not hull vertices and "every art vertex
            lies on a PyBullet vertex" is wrong for them; nor is "every
            extreme point of scipy's hull of the art vertices lies on a
            PyBullet vertex" usable: our boxes have vertices in the middle
            of hull edges/faces (e.g. a laptop lid's layer seam), and once
            posed, round-off makes qhull report some of them as hull
            vertices while PyBullet drops them (seen: 1.4e-2 off on a
            laptop lid, 4.8e-2 on a storage door). So the comparison is,
            for every mesh, convex or not:
              tool->art  every PyBullet vertex lies on an art vertex;
              art->tool  every art vertex lies inside (or on) the convex
                         hull of the PyBullet vertices: the largest signed
                         distance to the planes of that hull's facets
                         (0 or less inside).
            Together they say PyBullet's hull is the hull of our vertices,
            also for concave parts. Where PyBullet's vertices span no
            volume (a flat part) only tool->art is checked. Both within
            --pybullet-hull-tol (1e-3): for
            some inputs PyBullet's own hull construction moves vertices by a
            relative ~2e-4 of their offset from the centre of mass (seen with
            a plain 8-vertex box passed to createCollisionShape as numbers,
            so it is PyBullet's, not the OBJ's). The visual comparison
            (our vertices, PyBullet's kinematics and visual frames) holds the
            strict --tol.
  yourdfpy  URDF.update_cfg, then every geometry node of .scene (visual) and
            .collision_scene with its scene-graph transform.

Exit status 0 when everything passes, 1 when any check fails, 2 on bad usage.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import traceback
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

# --------------------------------------------------------------------------
# reporting


class Report:
    def __init__(self) -> None:
        self.results: list[dict] = []

    def add(self, obj: str, check: str, ok: bool, detail: str) -> bool:
        self.results.append({"object": obj, "check": check, "ok": bool(ok), "detail": detail})
        tag = "PASS" if ok else "FAIL"
        print(f"{tag}  {obj}  {check}: {detail}", flush=True)
        return ok

    @property
    def failures(self) -> list[dict]:
        return [r for r in self.results if not r["ok"]]


class CheckFailed(Exception):
    pass


def run_check(report: Report, obj: str, check: str, fn, *args, **kwargs):
    """Run fn; it returns a detail string (pass) or raises (fail)."""
    try:
        detail = fn(*args, **kwargs)
    except CheckFailed as e:
        report.add(obj, check, False, str(e))
        return False
    except Exception as e:  # a crash inside a tool is a failure too
        tb = traceback.format_exc(limit=4).strip().splitlines()
        report.add(obj, check, False, f"{type(e).__name__}: {e}  [{tb[-3].strip() if len(tb) > 2 else ''}]")
        return False
    report.add(obj, check, True, detail or "ok")
    return True


@contextlib.contextmanager
def capture_c_output():
    """Capture what C/C++ code writes to fds 1 and 2 (PyBullet prints there)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    buf = tempfile.TemporaryFile(mode="w+b")
    out: list[str] = []
    try:
        os.dup2(buf.fileno(), 1)
        os.dup2(buf.fileno(), 2)
        yield out
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])
        buf.seek(0)
        out.extend(l for l in buf.read().decode("utf-8", "replace").splitlines() if l.strip())
        buf.close()


# --------------------------------------------------------------------------
# geometry helpers


def nearest(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each point of a, the distance to the nearest point of b."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    if len(a) == 0:
        return np.zeros(0)
    if len(b) == 0:
        return np.full(len(a), np.inf)
    try:
        from scipy.spatial import cKDTree

        return cKDTree(b).query(a)[0]
    except ImportError:
        out = np.empty(len(a))
        for i in range(0, len(a), 2048):
            d = np.linalg.norm(a[i : i + 2048, None, :] - b[None, :, :], axis=2)
            out[i : i + 2048] = d.min(axis=1)
        return out


def set_error(art: np.ndarray, sim: np.ndarray) -> tuple[float, float]:
    """(max over art of dist to nearest sim, max over sim of dist to nearest art)."""
    return float(nearest(art, sim).max(initial=0.0)), float(nearest(sim, art).max(initial=0.0))


def outside_hull(points: np.ndarray, hull_points: np.ndarray) -> float | None:
    """How far the points lie outside the convex hull of hull_points: the max
    over points of the largest signed facet-plane distance, clipped at 0 (0 =
    all inside or on it). None when hull_points span no volume (flat)."""
    from scipy.spatial import ConvexHull

    hp = np.asarray(hull_points, dtype=np.float64).reshape(-1, 3)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return 0.0
    try:
        eq = ConvexHull(hp).equations  # unit outward normals n, offsets d: n.x + d
    except Exception:  # QhullError: fewer than 4 points, or all (nearly) coplanar
        return None
    return float(max(0.0, (pts @ eq[:, :3].T + eq[:, 3]).max()))


def quat_xyzw_to_mat(q) -> np.ndarray:
    x, y, z, w = (float(c) for c in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0:
        return np.eye(3)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def axis_angle_mat(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def rpy_mat(rpy) -> np.ndarray:
    r, p, y = rpy
    return axis_angle_mat([0, 0, 1], y) @ axis_angle_mat([0, 1, 0], p) @ axis_angle_mat([1, 0, 0], r)


def transform(points: np.ndarray, rot: np.ndarray, pos) -> np.ndarray:
    return np.asarray(points, dtype=np.float64) @ np.asarray(rot, dtype=np.float64).T + np.asarray(pos, dtype=np.float64)


def fmt(x: float) -> str:
    return f"{x:.2e}"


# glTF world is +Y up; the object frame is +Z up. The GLB's root node maps
# object (x, y, z) to glTF (x, z, -y); this maps glTF back to the object frame.
GLTF_TO_OBJECT = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])


# --------------------------------------------------------------------------
# the object folder


class ObjectFolder:
    def __init__(self, path: Path, art: str, work: Path):
        self.path = path.resolve()
        self.label = path.name or str(path)
        self.art = art
        self.work = work
        self.parts_json = json.loads((self.path / "parts.json").read_text())
        self.parts = sorted(self.parts_json["parts"], key=lambda p: p["index"])
        self.movable = [p for p in self.parts if p["motion"] != "static"]
        # pre-training objects (category "static"): rigid pieces joined to the
        # base by fixed URDF joints; elsewhere only part 0 may be static, and
        # check_parts rejects any other static part (so no fixed joint is expected)
        self.static_category = self.parts_json.get("category") == "static"
        self.fixed = [p for p in self.parts if p["index"] > 0 and p["motion"] == "static"] if self.static_category else []
        self._pose_cache: dict[tuple, dict[int, np.ndarray]] = {}
        # the largest coordinate the object reaches (boxes, pivots), at least 1
        reach = [abs(c) + abs(h) / 2 for p in self.parts for c, h in zip(p["bbox"]["center"], p["bbox"]["size"])]
        reach += [abs(c) for p in self.parts for c in (p.get("pivot") or [])]
        self.extent = max([1.0, float(self.parts_json.get("radius", 1.0))] + reach)

    # contract names (FORMATS.md, object.urdf): link `base` + `part_K`, joint `joint_K`
    @staticmethod
    def link_name(part) -> str:
        return "base" if part["index"] == 0 else f"part_{part['index']}"

    @staticmethod
    def joint_name(part) -> str:
        return f"joint_{part['index']}"

    def limits(self, part) -> tuple[float, float]:
        if part.get("limits") is not None:
            lo, hi = part["limits"]
            return float(lo), float(hi)
        vals = [float(v) for v in part.get("values", [0.0])]
        return min(0.0, min(vals)), max(vals)  # FORMATS.md: default for predictions

    def rest_values(self) -> list[float]:
        """The rest state: every motion value 0 (FORMATS.md). Not `--state 0`:
        a generated object's state 0 is random inside the limits."""
        return [0.0] * len(self.movable)

    def pose(self, values: list[float] | None = None, state: int | None = None) -> dict[int, np.ndarray]:
        """Run `art pose`; return {part index: posed vertices (N,3)}."""
        import trimesh

        key = ("state", state) if state is not None else tuple(values or [])
        if key in self._pose_cache:
            return self._pose_cache[key]
        out = Path(tempfile.mkdtemp(prefix="pose-", dir=self.work))
        shutil.rmtree(out)
        cmd = [self.art, "pose", str(self.path), "-o", str(out)]
        if state is not None:
            cmd += ["--state", str(state)]
        elif values is not None and len(values) > 0:
            # `--values=...` so that a negative first value is not taken for a flag
            cmd += ["--values=" + ",".join(repr(float(v)) for v in values)]
        else:  # no movable parts: every value is 0 in every state, so state 0 is the rest pose
            if self.movable:
                raise CheckFailed(f"internal: pose() without values for an object with {len(self.movable)} movable parts")
            cmd += ["--state", "0"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise CheckFailed(f"`{' '.join(cmd)}` failed ({r.returncode}): {r.stderr.strip()[-800:]}")
        posed = {}
        for p in self.parts:
            f = out / f"part_{p['index']}.obj"
            if not f.exists():
                raise CheckFailed(f"`art pose` wrote no {f.name}")
            m = trimesh.load(str(f), force="mesh", process=False)
            posed[p["index"]] = np.asarray(m.vertices, dtype=np.float64)
        self._pose_cache[key] = posed
        return posed


def configurations(obj: ObjectFolder, n: int, seed: int) -> list[list[float]]:
    rng = np.random.default_rng(seed)
    configs = [obj.rest_values()]
    for _ in range(n):
        configs.append([float(rng.uniform(*obj.limits(p))) for p in obj.movable])
    return configs


def config_str(values: list[float]) -> str:
    return "[" + ", ".join(f"{v:.4f}" for v in values) + "]"


class PoseStats:
    """Collects per-(config, part, source) point-set errors."""

    def __init__(self, tol: float):
        self.tol = tol
        self.worst = (0.0, "")
        self.max_fwd = 0.0
        self.max_bwd = 0.0
        self.count = 0
        self.bad: list[str] = []

    def add(self, where: str, art_v: np.ndarray, sim_v: np.ndarray, hull: bool = False) -> bool:
        """Compare two point sets; returns False when the tool's set is flat (hull=True only).

        hull=False: both ways, nearest vertex to nearest vertex.
        hull=True: sim_v is a convex hull of art_v (PyBullet's collision
        shape): tool->art is nearest vertex; art->tool is how far any art
        vertex lies outside the convex hull of sim_v (see the module doc).
        """
        self.count += 1
        spans = True
        if hull:
            bwd = float(nearest(sim_v, art_v).max(initial=0.0))
            fwd = outside_hull(art_v, sim_v)
            if fwd is None:  # flat: only tool->art
                spans, fwd = False, 0.0
        else:
            fwd, bwd = set_error(art_v, sim_v)
        self.max_fwd = max(self.max_fwd, fwd)
        self.max_bwd = max(self.max_bwd, bwd)
        e = max(fwd, bwd)
        if e > self.worst[0]:
            self.worst = (e, where)
        if not (e <= self.tol):
            self.bad.append(f"{where}: art->tool {fmt(fwd)}, tool->art {fmt(bwd)} ({len(art_v)} art / {len(sim_v)} tool vertices)")
        return spans

    def summary(self, what: str) -> tuple[bool, str]:
        e = max(self.max_fwd, self.max_bwd)
        msg = f"{what}: {self.count} comparisons, max err {fmt(e)} (art->tool {fmt(self.max_fwd)}, tool->art {fmt(self.max_bwd)}; tol {fmt(self.tol)})"
        if self.bad:
            more = f" (+{len(self.bad) - 3} more)" if len(self.bad) > 3 else ""
            return False, msg + " -- OVER TOLERANCE at " + "; ".join(self.bad[:3]) + more
        return True, msg

    def result(self, what: str) -> str:
        ok, msg = self.summary(what)
        if not ok:
            raise CheckFailed(msg)
        return msg


def combine(head: str, parts: list[tuple[bool, str]], hint: str = "") -> str:
    """Join summaries; raise CheckFailed (with all of them) when any failed."""
    text = head + "; ".join(m for _, m in parts)
    if not all(ok for ok, _ in parts):
        raise CheckFailed(text + (f"\n    diagnosis: {hint}" if hint else ""))
    return text


# --------------------------------------------------------------------------
# checks


def check_parts(obj: ObjectFolder) -> str:
    pj = obj.parts_json
    problems = []
    if pj.get("format") != "art-parts/1":
        problems.append(f"format is {pj.get('format')!r}, expected 'art-parts/1'")
    idx = [p["index"] for p in obj.parts]
    if idx != list(range(len(idx))):
        problems.append(f"part indices {idx} are not 0..{len(idx) - 1}")
    if not obj.parts or obj.parts[0]["motion"] != "static":
        problems.append("part 0 is not static")
    nstates = None
    for p in obj.parts:
        if p["motion"] not in ("static", "prismatic", "revolute"):
            problems.append(f"part {p['index']}: motion {p['motion']!r}")
        if p["index"] > 0 and p["motion"] == "static" and not obj.static_category:
            problems.append(f"part {p['index']}: only part 0 may be static (category {pj.get('category')!r}; only category 'static' may have more)")
        if p["motion"] != "static":
            ax = np.asarray(p.get("axis") or [0, 0, 0], dtype=float)
            if abs(np.linalg.norm(ax) - 1) > 1e-6:
                problems.append(f"part {p['index']}: axis {ax.tolist()} is not a unit vector")
            if p.get("pivot") is None:
                problems.append(f"part {p['index']}: no pivot")
            lo, hi = obj.limits(p)
            if not lo <= hi:
                problems.append(f"part {p['index']}: limits [{lo}, {hi}]")
        if not (obj.path / p["mesh"]).is_file():
            problems.append(f"part {p['index']}: mesh {p['mesh']} missing")
        n = len(p.get("values", []))
        nstates = n if nstates is None else nstates
        if n != nstates:
            problems.append(f"part {p['index']}: {n} values, part 0 has {nstates}")
    if problems:
        raise CheckFailed("; ".join(problems))
    kinds = ", ".join(f"{p['name']}:{p['motion']}" for p in obj.parts)
    note = f"; category 'static': {len(obj.fixed)} static non-base parts" if obj.fixed else ""
    return f"{len(obj.parts)} parts ({kinds}), {nstates} states{note}"


def _floats(s: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if s is None:
        return np.full(n, default)
    v = [float(x) for x in s.split()]
    if len(v) != n:
        raise CheckFailed(f"expected {n} numbers, got {s!r}")
    return np.array(v)


def check_urdf_contract(obj: ObjectFolder) -> str:
    root = ET.parse(obj.path / "object.urdf").getroot()
    if root.tag != "robot":
        raise CheckFailed(f"root element <{root.tag}>, expected <robot>")
    links = {l.get("name"): l for l in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}
    problems = []
    want_links = [obj.link_name(p) for p in obj.parts]
    if sorted(links) != sorted(want_links):
        problems.append(f"links {sorted(links)}, expected {sorted(want_links)}")
    want_joints = [obj.joint_name(p) for p in obj.movable + obj.fixed]
    if sorted(joints) != sorted(want_joints):
        problems.append(f"joints {sorted(joints)}, expected {sorted(want_joints)}")
    for p in obj.parts:
        ln = obj.link_name(p)
        link = links.get(ln)
        if link is None:
            continue
        inertial = link.find("inertial")
        if inertial is None or inertial.find("mass") is None:
            problems.append(f"link {ln}: no <inertial>/<mass>")
        elif not float(inertial.find("mass").get("value")) > 0:
            problems.append(f"link {ln}: mass {inertial.find('mass').get('value')}")
        for kind in ("visual", "collision"):
            els = link.findall(kind)
            if len(els) != 1:
                problems.append(f"link {ln}: {len(els)} <{kind}>, expected 1")
                continue
            mesh = els[0].find("geometry/mesh")
            if mesh is None or mesh.get("filename") != p["mesh"]:
                problems.append(f"link {ln}: <{kind}> mesh {None if mesh is None else mesh.get('filename')!r}, expected {p['mesh']!r}")
        if p["motion"] == "static" and p not in obj.fixed:
            continue  # the base
        jn = obj.joint_name(p)
        j = joints.get(jn)
        if j is None:
            continue
        if p in obj.fixed:
            # static-category piece: a fixed joint from base (where the piece sits
            # is the posed-vertex checks' business: joint origin + visual origin)
            if j.get("type") != "fixed":
                problems.append(f"{jn}: type {j.get('type')}, expected fixed (static part of a 'static' object)")
            if j.find("parent") is None or j.find("parent").get("link") != "base":
                problems.append(f"{jn}: parent is not base")
            if j.find("child") is None or j.find("child").get("link") != ln:
                problems.append(f"{jn}: child is not {ln}")
            continue
        if j.get("type") != p["motion"]:
            problems.append(f"{jn}: type {j.get('type')}, expected {p['motion']}")
        if j.find("parent") is None or j.find("parent").get("link") != "base":
            problems.append(f"{jn}: parent is not base")
        if j.find("child") is None or j.find("child").get("link") != ln:
            problems.append(f"{jn}: child is not {ln}")
        org = j.find("origin")
        xyz = _floats(None if org is None else org.get("xyz"), 3)
        rpy = _floats(None if org is None else org.get("rpy"), 3)
        if np.abs(xyz - np.asarray(p["pivot"], float)).max() > 1e-9:
            problems.append(f"{jn}: origin {xyz.tolist()} != pivot {p['pivot']}")
        # the axis is given in the joint frame: rotate it into the object frame
        ax_el = j.find("axis")
        ax = rpy_mat(rpy) @ _floats(None if ax_el is None else ax_el.get("xyz"), 3, 0.0)
        if ax_el is None:
            ax = rpy_mat(rpy) @ np.array([1.0, 0, 0])
        if np.abs(ax - np.asarray(p["axis"], float)).max() > 1e-9:
            problems.append(f"{jn}: axis {ax.tolist()} != {p['axis']}")
        lim = j.find("limit")
        lo, hi = obj.limits(p)
        if lim is None:
            problems.append(f"{jn}: no <limit>")
        elif abs(float(lim.get("lower", 0)) - lo) > 1e-9 or abs(float(lim.get("upper", 0)) - hi) > 1e-9:
            problems.append(f"{jn}: limit [{lim.get('lower')}, {lim.get('upper')}] != [{lo}, {hi}]")
    if problems:
        raise CheckFailed("; ".join(problems))
    nfix = f" ({len(obj.fixed)} fixed)" if obj.fixed else ""
    return f"{len(links)} links, {len(joints)} joints{nfix} match parts.json"


def check_obj(obj: ObjectFolder) -> str:
    import trimesh

    files = sorted((obj.path / "meshes").glob("*.obj"))
    if not files:
        raise CheckFailed("no meshes/*.obj")
    info = []
    for f in files:
        m = trimesh.load(str(f), process=False)
        if isinstance(m, trimesh.Scene):
            if not m.geometry:
                raise CheckFailed(f"{f.name}: loads as an empty scene")
            nv = sum(len(g.vertices) for g in m.geometry.values())
            nf = sum(len(g.faces) for g in m.geometry.values())
        else:
            nv, nf = len(m.vertices), len(m.faces)
        if nv == 0 or nf == 0:
            raise CheckFailed(f"{f.name}: {nv} vertices, {nf} faces")
        info.append(f"{f.name} {nv}v/{nf}f")
    # `art pose` at rest must return the stored vertices, in the same order
    # (rest = every value 0, passed explicitly; `--state 0` only without movable parts)
    rest = obj.pose(obj.rest_values())
    how = "--values=" + ",".join("0" for _ in obj.movable) if obj.movable else "--state 0"
    worst = 0.0
    bad = []
    for p in obj.parts:
        mesh_path = obj.path / p["mesh"]
        stored = np.asarray(trimesh.load(str(mesh_path), force="mesh", process=False).vertices)
        posed = rest[p["index"]]
        if stored.shape != posed.shape:
            raise CheckFailed(f"part {p['index']}: `art pose {how}` has {posed.shape[0]} vertices, {p['mesh']} has {stored.shape[0]}")
        e = float(np.abs(stored - posed).max(initial=0.0))
        worst = max(worst, e)
        if e > 1e-6:
            bad.append(f"part {p['index']} ({p['mesh']}, {len(stored)} vertices): up to {fmt(e)}" + reorder_diagnosis(mesh_path, stored, posed))
    if bad:
        raise CheckFailed(f"`art pose {how}` (rest) moves vertices, same order expected: " + "; ".join(bad))
    return f"trimesh loads {', '.join(info)}; `art pose {how}` (rest) = stored vertices (max {fmt(worst)})"

def check_mesh_volume(obj: ObjectFolder) -> str:
    """Closed reconstructed meshes (by art's own edge count) read as volumes."""
    import trimesh

    report = json.loads((obj.path / "mesh_report.json").read_text())
    if report.get("format") != "art-mesh-report/1":
        raise CheckFailed(f"mesh_report.json: format {report.get('format')!r}, expected 'art-mesh-report/1'")
    entries = {e["index"]: e for e in report.get("parts", [])}
    if sorted(entries) != [p["index"] for p in obj.parts]:
        raise CheckFailed(f"mesh_report.json lists parts {sorted(entries)}, parts.json {[p['index'] for p in obj.parts]}")
    info, bad = [], []
    for p in obj.parts:
        e = entries[p["index"]]
        if e["mesh"] != p["mesh"]:
            bad.append(f"part {p['index']}: mesh_report.json names {e['mesh']}, parts.json {p['mesh']}")
            continue
        m = trimesh.load(str(obj.path / p["mesh"]), force="mesh", process=True)
        m.merge_vertices(merge_tex=True, merge_norm=True)
        wt, vol = bool(m.is_watertight), bool(m.is_volume)
        closed = bool(e["closed"])
        what = f"{Path(p['mesh']).name} {len(m.vertices)}v/{len(m.faces)}f"
        if len(m.faces) != e["triangles"]:
            bad.append(f"{what}: art wrote {e['triangles']} triangles")
        if closed:
            if not vol:
                bad.append(
                    f"{what}: art counts it closed (0 boundary / non-manifold / inconsistent edges) but trimesh says "
                    f"is_watertight={wt}, is_winding_consistent={bool(m.is_winding_consistent)}, is_volume={vol}"
                )
                continue
            info.append(f"{what} volume {float(m.volume):.4g}" + (" (box fallback)" if e.get("box_fallback") else ""))
        else:
            info.append(
                f"{what} open ({e['boundary_edges']} boundary, {e['non_manifold_edges']} non-manifold edges in art; "
                f"trimesh is_watertight={wt}, is_volume={vol}): not required to be a volume"
            )
    if bad:
        raise CheckFailed("; ".join(bad))
    return "trimesh (process=True, vertices merged across seams): " + ", ".join(info)


def reorder_diagnosis(mesh_path: Path, stored: np.ndarray, posed: np.ndarray) -> str:
    """When the posed vertices are the stored ones in another order, say which."""
    ks = np.lexsort(stored.T[::-1])
    kp = np.lexsort(posed.T[::-1])
    if float(np.abs(stored[ks] - posed[kp]).max(initial=0.0)) > 1e-6:
        return " (not a reordering: the vertex sets differ)"
    first_use: list[int] = []
    seen: set[int] = set()
    for line in mesh_path.read_text(errors="replace").splitlines():
        if line.startswith("f "):
            for tok in line.split()[1:]:
                i = int(tok.split("/")[0])
                i = i - 1 if i > 0 else len(stored) + i
                if i not in seen:
                    seen.add(i)
                    first_use.append(i)
    if len(first_use) == len(stored) and float(np.abs(stored[first_use] - posed).max(initial=0.0)) <= 1e-6:
        return (" -- the same vertices, reordered into the order the faces first use them (the OBJ's own order is not"
                " first-use order): art's OBJ reader re-indexes (tobj single_index), so `art pose` does not keep the vertex order")
    return " -- the same vertex set in another order"



# ---- GLB


class Glb:
    COMPONENTS = {5120: ("b", 1), 5121: ("B", 1), 5122: ("h", 2), 5123: ("H", 2), 5125: ("I", 4), 5126: ("f", 4)}
    NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}

    def __init__(self, path: Path):
        data = path.read_bytes()
        magic, version, length = struct.unpack_from("<4sII", data, 0)
        if magic != b"glTF" or version != 2:
            raise CheckFailed(f"not a glTF 2 binary (magic {magic!r}, version {version})")
        if length != len(data):
            raise CheckFailed(f"header length {length} != file size {len(data)}")
        off, self.json, self.bin = 12, None, b""
        while off < len(data):
            clen, ctype = struct.unpack_from("<II", data, off)
            chunk = data[off + 8 : off + 8 + clen]
            if ctype == 0x4E4F534A:
                self.json = json.loads(chunk.decode("utf-8"))
            elif ctype == 0x004E4942:
                self.bin = chunk
            off += 8 + clen
        if self.json is None:
            raise CheckFailed("no JSON chunk")

    def accessor(self, i: int) -> np.ndarray:
        a = self.json["accessors"][i]
        if "sparse" in a:
            raise CheckFailed(f"accessor {i} is sparse (not handled by this test)")
        fmtc, size = self.COMPONENTS[a["componentType"]]
        n = self.NCOMP[a["type"]]
        bv = self.json["bufferViews"][a["bufferView"]]
        if bv.get("buffer", 0) != 0:
            raise CheckFailed("external buffers are not handled by this test")
        start = bv.get("byteOffset", 0) + a.get("byteOffset", 0)
        stride = bv.get("byteStride", size * n)
        count = a["count"]
        if count == 0:
            return np.zeros((0, n))
        if start + (count - 1) * stride + size * n > len(self.bin):
            raise CheckFailed(f"accessor {i} runs past the end of the binary chunk")
        raw = np.frombuffer(self.bin, dtype=np.dtype("<" + fmtc), count=(count - 1) * stride // size + n, offset=start)
        out = np.lib.stride_tricks.as_strided(raw, shape=(count, n), strides=(stride, size)).astype(np.float64)
        if a.get("normalized"):
            raise CheckFailed(f"accessor {i} is normalized (not expected here)")
        return out

    @staticmethod
    def local_matrix(node, t=None, r=None, s=None) -> np.ndarray:
        if "matrix" in node and t is None and r is None:
            return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
        m = np.eye(4)
        t = np.asarray(node.get("translation", [0, 0, 0]) if t is None else t, dtype=np.float64)
        r = node.get("rotation", [0, 0, 0, 1]) if r is None else r
        s = np.asarray(node.get("scale", [1, 1, 1]) if s is None else s, dtype=np.float64)
        m[:3, :3] = quat_xyzw_to_mat(r) @ np.diag(s)
        m[:3, 3] = t
        return m

    def parents(self) -> dict[int, int]:
        par = {}
        for i, n in enumerate(self.json.get("nodes", [])):
            for c in n.get("children", []):
                par[c] = i
        return par

    def world_matrix(self, i: int, override: dict[int, np.ndarray] | None = None) -> np.ndarray:
        par = self.parents()
        m = np.eye(4)
        while i is not None:
            local = override[i] if override and i in override else self.local_matrix(self.json["nodes"][i])
            m = local @ m
            i = par.get(i)
        return m

    def mesh_positions(self, node_index: int) -> np.ndarray:
        node = self.json["nodes"][node_index]
        mesh = self.json["meshes"][node["mesh"]]
        return np.concatenate([self.accessor(pr["attributes"]["POSITION"]) for pr in mesh["primitives"]])


def check_glb(obj: ObjectFolder, configs: list[list[float]], tol: float) -> str:
    import trimesh

    path = obj.path / "object.glb"
    # 1. trimesh loads it (defaults, as a user would) and sees one node per part
    scene = trimesh.load(str(path), force="scene")
    names = [p["name"] for p in obj.parts]
    geom_nodes = set(scene.graph.nodes_geometry)
    missing = [n for n in names if n not in geom_nodes]
    if missing:
        raise CheckFailed(f"trimesh scene has no geometry node named {missing} (nodes with geometry: {sorted(geom_nodes)})")
    # 2. the JSON: exactly one node per part name, each with a mesh, translation only
    g = Glb(path)
    nodes = g.json.get("nodes", [])
    problems = []
    by_name: dict[str, int] = {}
    for n in names:
        hits = [i for i, nd in enumerate(nodes) if nd.get("name") == n]
        if len(hits) != 1:
            problems.append(f"{len(hits)} nodes named {n!r}, expected 1")
            continue
        by_name[n] = hits[0]
        nd = nodes[hits[0]]
        if "mesh" not in nd:
            problems.append(f"node {n!r} has no mesh")
        if "matrix" in nd or any(abs(a - b) > 1e-7 for a, b in zip(nd.get("rotation", [0, 0, 0, 1]), [0, 0, 0, 1])) or any(
            abs(a - 1) > 1e-7 for a in nd.get("scale", [1, 1, 1])
        ):
            problems.append(f"node {n!r} carries rotation/scale/matrix (contract: translation = pivot only)")
    if len(set(g.parents().get(i) for i in by_name.values())) > 1:
        problems.append("part nodes do not share one parent (root) node")
    if problems:
        raise CheckFailed("; ".join(problems))
    # 3. node origin = pivot (base: origin), in the object frame
    worst_pivot = 0.0
    for p in obj.parts:
        origin = GLTF_TO_OBJECT @ g.world_matrix(by_name[p["name"]])[:3, 3]
        want = np.zeros(3) if p["motion"] == "static" else np.asarray(p["pivot"], float)
        d = float(np.linalg.norm(origin - want))
        worst_pivot = max(worst_pivot, d)
        if d > tol:
            problems.append(f"node {p['name']!r} origin {origin.round(6).tolist()} != pivot {np.round(want, 6).tolist()}")
    # 4. rest geometry = the OBJs (point sets), also as trimesh reports it
    rest_local = {p["index"]: g.mesh_positions(by_name[p["name"]]) for p in obj.parts}
    rest = obj.pose(obj.rest_values())
    stats = PoseStats(tol)
    for p in obj.parts:
        w = g.world_matrix(by_name[p["name"]])
        v = transform(rest_local[p["index"]], GLTF_TO_OBJECT @ w[:3, :3], GLTF_TO_OBJECT @ w[:3, 3])
        stats.add(f"rest {p['name']}", rest[p["index"]], v)
        T, gname = scene.graph.get(p["name"])
        tv = trimesh.transform_points(np.asarray(scene.geometry[gname].vertices), T) @ GLTF_TO_OBJECT.T
        stats.add(f"rest {p['name']} (trimesh)", rest[p["index"]], tv)
    # 5. moving a part node along its axis = `art pose`
    par = g.parents()
    for values in configs[1:]:
        posed = obj.pose(values)
        override = {}
        for p, val in zip(obj.movable, values):
            i = by_name[p["name"]]
            nd = nodes[i]
            parent_w = g.world_matrix(par[i]) if i in par else np.eye(4)
            # the joint axis in the parent node's frame
            ax = np.linalg.inv(parent_w[:3, :3]) @ (GLTF_TO_OBJECT.T @ np.asarray(p["axis"], float))
            loc = g.local_matrix(nd)
            if p["motion"] == "revolute":
                m = np.eye(4)
                m[:3, :3] = axis_angle_mat(ax, val)
                loc = np.block([[m[:3, :3] @ loc[:3, :3], loc[:3, 3:4]], [np.zeros((1, 3)), np.ones((1, 1))]])
            else:
                loc = loc.copy()
                loc[:3, 3] += val * ax
            override[i] = loc
        for p in obj.parts:
            w = g.world_matrix(by_name[p["name"]], override)
            v = transform(rest_local[p["index"]], GLTF_TO_OBJECT @ w[:3, :3], GLTF_TO_OBJECT @ w[:3, 3])
            stats.add(f"{config_str(values)} {p['name']}", posed[p["index"]], v)
    # 6. the optional animation: first key = state 0, last key = last state
    anim_note = "no animation"
    anims = g.json.get("animations", [])
    if anims:
        an = anims[0]
        nstates = len(obj.parts[0].get("values", [0]))
        for key, state in (("first", 0), ("last", nstates - 1)):
            override = {}
            for ch in an["channels"]:
                smp = an["samplers"][ch["sampler"]]
                out = g.accessor(smp["output"])
                val = out[0] if key == "first" else out[-1]
                i = ch["target"]["node"]
                nd = nodes[i]
                prev = override.get(i)
                t = nd.get("translation", [0, 0, 0]) if prev is None else prev[0]
                r = nd.get("rotation", [0, 0, 0, 1]) if prev is None else prev[1]
                if ch["target"]["path"] == "translation":
                    t = val
                elif ch["target"]["path"] == "rotation":
                    r = val
                else:
                    problems.append(f"animation channel path {ch['target']['path']!r} not handled")
                override[i] = (t, r)
            mats = {i: g.local_matrix(nodes[i], t, r) for i, (t, r) in override.items()}
            posed = obj.pose(state=state)
            for p in obj.parts:
                w = g.world_matrix(by_name[p["name"]], mats)
                v = transform(rest_local[p["index"]], GLTF_TO_OBJECT @ w[:3, :3], GLTF_TO_OBJECT @ w[:3, 3])
                stats.add(f"animation {key} key vs state {state} {p['name']}", posed[p["index"]], v)
        anim_note = f"animation {an.get('name', 0)!r} ({len(an['channels'])} channels) first/last keys = states 0/{nstates - 1}"
    ok, detail = stats.summary("GLB geometry vs OBJ/`art pose`")
    if problems or not ok:
        raise CheckFailed("; ".join(problems + [detail]))
    return f"{len(names)} part nodes {names}; node origins = pivots (max {fmt(worst_pivot)}); {anim_note}; {detail}"


def check_validator(obj: ObjectFolder, node: str, modules: str | None) -> str:
    script = Path(__file__).with_name("validate_glb.mjs")
    cmd = [node, str(script)] + (["--modules", modules] if modules else []) + [str(obj.path / "object.glb")]
    r = subprocess.run(cmd, capture_output=True, text=True)
    out = (r.stdout + r.stderr).strip()
    lines = out.splitlines()
    if r.returncode != 0:
        raise CheckFailed("\n    ".join(["validator reports errors (or failed):"] + lines[:40]))
    head = lines[0].split(": ", 2)[-1] if lines else out
    extra = ("; " + " | ".join(l.strip() for l in lines[1:6])) if len(lines) > 1 else ""
    return head + extra


# ---- MuJoCo


def check_mujoco(obj: ObjectFolder, configs: list[list[float]], tol: float) -> str:
    import mujoco

    try:
        m = mujoco.MjModel.from_xml_path(str(obj.path / "object.urdf"))
    except Exception as e:
        raise CheckFailed(f"MjModel.from_xml_path rejects object.urdf: {e}")
    d = mujoco.MjData(m)
    problems = []
    bodies = {m.body(i).name: i for i in range(1, m.nbody)}
    want = [obj.link_name(p) for p in obj.parts]
    if sorted(bodies) != sorted(want):
        problems.append(f"bodies {sorted(bodies)} (besides world), expected one per link {sorted(want)} (base fused into world?)")
    if "base" in bodies:
        b = bodies["base"]
        if m.body_parentid[b] != 0 or m.body_jntnum[b] != 0:
            problems.append(f"base: parent {m.body_parentid[b]}, {m.body_jntnum[b]} joints (expected child of world, fixed)")
    if m.njnt != len(obj.movable) or m.nq != len(obj.movable):
        fx = f" (fixed URDF joints make no MuJoCo joint: {len(obj.fixed)} fixed not counted)" if obj.fixed else ""
        problems.append(f"{m.njnt} joints / nq={m.nq}, expected {len(obj.movable)}{fx}")
    # static-category pieces: fusestatic="false" keeps each its own body, a
    # child of base, welded (no joint) -- what MuJoCo 4.0.1 does with them
    for p in obj.fixed:
        b = bodies.get(obj.link_name(p))
        if b is None:
            continue
        if m.body(m.body_parentid[b]).name != "base" or m.body_jntnum[b] != 0:
            problems.append(
                f"{obj.link_name(p)} (fixed joint {obj.joint_name(p)}): parent {m.body(m.body_parentid[b]).name!r}, "
                f"{m.body_jntnum[b]} joints (expected a child of 'base' with no joint)"
            )
    mujoco.mj_forward(m, d)
    jtype = {"prismatic": mujoco.mjtJoint.mjJNT_SLIDE, "revolute": mujoco.mjtJoint.mjJNT_HINGE}
    qadr = {}
    for p in obj.movable:
        jn = obj.joint_name(p)
        try:
            j = m.joint(jn).id
        except KeyError:
            problems.append(f"no joint {jn}")
            continue
        qadr[p["index"]] = m.jnt_qposadr[j]
        if m.jnt_type[j] != jtype[p["motion"]]:
            problems.append(f"{jn}: type {mujoco.mjtJoint(m.jnt_type[j]).name}, expected {jtype[p['motion']].name}")
        lo, hi = obj.limits(p)
        if not m.jnt_limited[j] or abs(m.jnt_range[j][0] - lo) > 1e-9 or abs(m.jnt_range[j][1] - hi) > 1e-9:
            problems.append(f"{jn}: range {m.jnt_range[j].tolist()} limited={bool(m.jnt_limited[j])}, expected [{lo}, {hi}]")
        bid = m.jnt_bodyid[j]
        if m.body(bid).name != obj.link_name(p) or m.body(m.body_parentid[bid]).name != "base":
            problems.append(f"{jn}: moves body {m.body(bid).name!r} (parent {m.body(m.body_parentid[bid]).name!r}), expected {obj.link_name(p)!r} under 'base'")
        if np.abs(d.xaxis[j] - np.asarray(p["axis"], float)).max() > 1e-6:
            problems.append(f"{jn}: world axis {d.xaxis[j].round(6).tolist()} != {p['axis']}")
        if p["motion"] == "revolute":
            ax = np.asarray(p["axis"], float)
            r = d.xanchor[j] - np.asarray(p["pivot"], float)
            off = float(np.linalg.norm(r - r.dot(ax) * ax))
            if off > tol:
                problems.append(f"{jn}: anchor {d.xanchor[j].round(6).tolist()} is {fmt(off)} off the pivot axis")
    if problems:
        raise CheckFailed("; ".join(problems))
    # posed mesh vertices: mesh_vert (mesh frame) -> world with geom_xpos/xmat
    geoms: dict[int, list[int]] = {}
    for gi in range(m.ngeom):
        if m.geom_type[gi] == mujoco.mjtGeom.mjGEOM_MESH:
            geoms.setdefault(int(m.geom_bodyid[gi]), []).append(gi)
    for p in obj.parts:
        if not geoms.get(bodies[obj.link_name(p)]):
            raise CheckFailed(f"body {obj.link_name(p)} has no mesh geom")
    stats = PoseStats(tol)
    for values in configs:
        posed = obj.pose(values)
        for p, gi, name, v in mujoco_posed_geoms(m, d, obj, bodies, qadr, geoms, values):
            stats.add(f"{config_str(values)} {p['name']} geom {gi} ({name})", posed[p["index"]], v)
    warn = [f"{mujoco.mjtWarning(i).name}x{w.number}" for i, w in enumerate(d.warning) if w.number]
    if warn:
        raise CheckFailed(f"MuJoCo warnings: {warn}")
    kinds = ", ".join(f"{obj.joint_name(p)}:{mujoco.mjtJoint(m.jnt_type[m.joint(obj.joint_name(p)).id]).name}" for p in obj.movable)
    if obj.fixed:
        kinds = (kinds + "; " if kinds else "") + f"{len(obj.fixed)} fixed links welded to base (no MuJoCo joint)"
    ngeo = sum(len(v) for v in geoms.values())
    return f"{m.nbody - 1} bodies {sorted(bodies)}, joints {kinds or 'none'}, {ngeo} mesh geoms; " + stats.result("posed vertices")


def mujoco_posed_geoms(m, d, obj: ObjectFolder, bodies, qadr, geoms, values):
    """MuJoCo's posed mesh vertices at the movable parts' `values`: yields
    (part, geom index, mesh name, world vertices) for every mesh geom."""
    import mujoco

    d.qpos[:] = 0
    for p, v in zip(obj.movable, values):
        d.qpos[qadr[p["index"]]] = v
    mujoco.mj_forward(m, d)
    for p in obj.parts:
        for gi in geoms[bodies[obj.link_name(p)]]:
            mid = m.geom_dataid[gi]
            a, n = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
            yield p, gi, m.mesh(mid).name, transform(m.mesh_vert[a : a + n], d.geom_xmat[gi].reshape(3, 3), d.geom_xpos[gi])


# ---- the browser viewer's pose function (art view), under Node


NODE_POSE = r"""
const pose = require(process.argv[1]);
const job = JSON.parse(require("fs").readFileSync(0, "utf8"));
const out = job.configs.map((values) => job.parts.map((p, k) => {
  const t = pose.worldFromRest(p, values[k]);
  return job.rest[k].map((x) => pose.apply(t, x));
}));
process.stdout.write(JSON.stringify(out));
"""


def check_viewer_pose(obj: ObjectFolder, configs: list[list[float]], tol: float, node: str, pose_js: Path) -> str:
    """`art view`'s JavaScript pose function (crates/art-view/web/pose.js,
    the file the page embeds), run under Node on each part's rest-state mesh
    vertices, against MuJoCo's posed mesh vertices of object.urdf."""
    import mujoco
    import trimesh

    m = mujoco.MjModel.from_xml_path(str(obj.path / "object.urdf"))
    d = mujoco.MjData(m)
    bodies = {m.body(i).name: i for i in range(1, m.nbody)}
    qadr = {p["index"]: m.jnt_qposadr[m.joint(obj.joint_name(p)).id] for p in obj.movable}
    geoms: dict[int, list[int]] = {}
    for gi in range(m.ngeom):
        if m.geom_type[gi] == mujoco.mjtGeom.mjGEOM_MESH:
            geoms.setdefault(int(m.geom_bodyid[gi]), []).append(gi)
    rest = []
    for p in obj.parts:
        mesh = trimesh.load(str(obj.path / p["mesh"]), force="mesh", process=False)
        rest.append(np.asarray(mesh.vertices, dtype=np.float64))
    movable = {p["index"]: i for i, p in enumerate(obj.movable)}
    per_part = [[(c[movable[p["index"]]] if p["index"] in movable else 0.0) for p in obj.parts] for c in configs]
    job = {
        "parts": [{"motion": p["motion"], "axis": p.get("axis"), "pivot": p.get("pivot")} for p in obj.parts],
        "configs": per_part,
        "rest": [r.tolist() for r in rest],
    }
    r = subprocess.run([node, "-e", NODE_POSE, str(pose_js)], input=json.dumps(job), capture_output=True, text=True)
    if r.returncode != 0:
        raise CheckFailed(f"node {pose_js.name} failed ({r.returncode}): {r.stderr.strip()[-800:]}")
    viewer = json.loads(r.stdout)
    stats = PoseStats(tol)
    for values, posed in zip(configs, viewer):
        for p, gi, name, v in mujoco_posed_geoms(m, d, obj, bodies, qadr, geoms, values):
            k = obj.parts.index(p)
            stats.add(f"{config_str(values)} {p['name']} geom {gi} ({name})", np.asarray(posed[k]), v)
    return stats.result("viewer-posed vertices against MuJoCo")


# ---- PyBullet


def check_pybullet(obj: ObjectFolder, configs: list[list[float]], tol: float, hull_tol: float) -> str:
    import trimesh

    with capture_c_output():
        import pybullet as pb
    cid = pb.connect(pb.DIRECT)
    try:
        with capture_c_output() as said:
            try:
                body = pb.loadURDF(str(obj.path / "object.urdf"), useFixedBase=True, physicsClientId=cid)
            except pb.error as e:
                body = None
                err = str(e)
        said = [l for l in said if "pybullet build time" not in l]
        if body is None:
            raise CheckFailed(f"loadURDF fails: {err}; PyBullet says: {' | '.join(said[-10:])}")
        problems = []
        base_name = pb.getBodyInfo(body, physicsClientId=cid)[0].decode()
        if base_name != "base":
            problems.append(f"base link is {base_name!r}")
        nj = pb.getNumJoints(body, physicsClientId=cid)
        joints = {}
        for j in range(nj):
            info = pb.getJointInfo(body, j, physicsClientId=cid)
            joints[info[1].decode()] = (j, info)
        # getNumJoints counts fixed joints too (static-category pieces)
        if nj != len(obj.movable) + len(obj.fixed):
            fx = f" + {len(obj.fixed)} fixed" if obj.fixed else ""
            problems.append(f"{nj} joints, expected {len(obj.movable)}{fx}")
        jtype = {"prismatic": pb.JOINT_PRISMATIC, "revolute": pb.JOINT_REVOLUTE, "static": pb.JOINT_FIXED}
        link_of = {0: -1}
        for p in obj.movable + obj.fixed:
            jn = obj.joint_name(p)
            if jn not in joints:
                problems.append(f"no joint {jn}")
                continue
            j, info = joints[jn]
            link_of[p["index"]] = j
            if info[2] != jtype[p["motion"]]:
                problems.append(f"{jn}: type {info[2]}, expected {jtype[p['motion']]}")
            if info[12].decode() != obj.link_name(p) or info[16] != -1:
                problems.append(f"{jn}: child {info[12].decode()!r}, parent index {info[16]}")
            if p["motion"] == "static":
                continue
            lo, hi = obj.limits(p)
            if abs(info[8] - lo) > 1e-9 or abs(info[9] - hi) > 1e-9:
                problems.append(f"{jn}: limits [{info[8]}, {info[9]}], expected [{lo}, {hi}]")
        if problems:
            raise CheckFailed("; ".join(problems))

        def rot(q):
            return np.asarray(pb.getMatrixFromQuaternion(q), dtype=np.float64).reshape(3, 3)

        def frames(link):
            """(COM frame, URDF link frame) in world, each (R, t)."""
            if link == -1:
                pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
                ipos, iorn = pb.getDynamicsInfo(body, -1, physicsClientId=cid)[3:5]
                R, t = rot(orn), np.asarray(pos)
                Ri = rot(iorn)
                RL = R @ Ri.T
                return (R, t), (RL, t - RL @ np.asarray(ipos))
            st = pb.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=cid)
            return (rot(st[1]), np.asarray(st[0])), (rot(st[5]), np.asarray(st[4]))

        visuals: dict[int, list] = {}
        for vs in pb.getVisualShapeData(body, physicsClientId=cid):
            visuals.setdefault(vs[1], []).append(vs)
        vis_verts = {}
        for p in obj.parts:
            lk = link_of[p["index"]]
            if not visuals.get(lk):
                raise CheckFailed(f"link {obj.link_name(p)} has no visual shape")
            for k, vs in enumerate(visuals[lk]):
                if vs[2] != pb.GEOM_MESH:
                    raise CheckFailed(f"link {obj.link_name(p)} visual {k} is geometry type {vs[2]}, not a mesh")
                f = vs[4].decode()
                mv = np.asarray(trimesh.load(f, force="mesh", process=False).vertices) * np.asarray(vs[3])
                vis_verts[(p["index"], k)] = transform(mv, rot(vs[6]), vs[5])
        vstats, cstats = PoseStats(tol), PoseStats(hull_tol)
        flat = []
        for values in configs:
            posed = obj.pose(values)
            for p, v in zip(obj.movable, values):
                pb.resetJointState(body, link_of[p["index"]], v, physicsClientId=cid)
            for p in obj.parts:
                lk = link_of[p["index"]]
                (Rc, tc), (Rl, tl) = frames(lk)
                art_v = posed[p["index"]]
                for k in range(len(visuals[lk])):
                    vstats.add(f"{config_str(values)} {p['name']} visual {k}", art_v, transform(vis_verts[(p["index"], k)], Rl, tl))
                n, cv = pb.getMeshData(body, lk, physicsClientId=cid)
                if n == 0:
                    raise CheckFailed(f"getMeshData returns no vertices for link {obj.link_name(p)}")
                # a hull, for convex and concave parts alike: tool vertices on art
                # vertices, art vertices inside the tool's hull (module doc)
                if not cstats.add(f"{config_str(values)} {p['name']} collision", art_v, transform(np.asarray(cv), Rc, tc), hull=True):
                    flat.append(p["name"])
        jkind = {pb.JOINT_REVOLUTE: "revolute", pb.JOINT_PRISMATIC: "prismatic", pb.JOINT_FIXED: "fixed"}
        kinds = ", ".join(f"{jn}:{jkind.get(i[2], i[2])}" for jn, (_, i) in sorted(joints.items())) or "none"
        note = f" (flat parts {sorted(set(flat))}: only tool->art)" if flat else ""
        vis = vstats.summary("posed visual vertices")
        col = cstats.summary("posed collision hulls (getMeshData; art->tool = art vertex outside the tool hull)")
        col = (col[0], col[1] + note)
        head = f"loadURDF ok (joints {kinds}" + (f"; PyBullet said: {' | '.join(said[-3:])}" if said else "") + "); "
        hint = ""
        if not vis[0]:
            hint = "the visual vertices disagree: check the <visual><origin> offsets and joint origins/axes against parts.json"
        elif not col[0]:
            hint = "visual agrees but PyBullet's collision hull does not: check the <collision><origin> and <inertial><origin> offsets"
        return combine(head, [vis, col], hint)
    finally:
        pb.disconnect(physicsClientId=cid)


# ---- yourdfpy


def check_yourdfpy(obj: ObjectFolder, configs: list[list[float]], tol: float) -> str:
    import yourdfpy

    try:
        u = yourdfpy.URDF.load(
            str(obj.path / "object.urdf"),
            build_scene_graph=True,
            load_meshes=True,
            build_collision_scene_graph=True,
            load_collision_meshes=True,
        )
    except Exception as e:
        raise CheckFailed(f"URDF.load rejects object.urdf: {type(e).__name__}: {e}")
    problems = []
    if not u.validate():
        problems.append("URDF.validate() is False")
    if u.base_link != "base":
        problems.append(f"base link {u.base_link!r}")
    want = sorted(obj.joint_name(p) for p in obj.movable)
    if sorted(u.actuated_joint_names) != want:
        problems.append(f"actuated joints {u.actuated_joint_names}, expected {want}")
    want_fixed = sorted(obj.joint_name(p) for p in obj.fixed)
    have_fixed = sorted(n for n, j in u.joint_map.items() if j.type == "fixed")
    if have_fixed != want_fixed:
        problems.append(f"fixed joints {have_fixed}, expected {want_fixed}")
    for p in obj.fixed:
        j = u.joint_map.get(obj.joint_name(p))
        if j is not None and (j.parent != "base" or j.child != obj.link_name(p)):
            problems.append(f"{j.name}: {j.parent} -> {j.child}, expected base -> {obj.link_name(p)}")
    for p in obj.movable:
        j = u.joint_map.get(obj.joint_name(p))
        if j is None:
            continue
        lo, hi = obj.limits(p)
        if j.type != p["motion"] or j.limit is None or abs(j.limit.lower - lo) > 1e-9 or abs(j.limit.upper - hi) > 1e-9:
            problems.append(f"{j.name}: {j.type} [{None if j.limit is None else (j.limit.lower, j.limit.upper)}], expected {p['motion']} [{lo}, {hi}]")
    if problems:
        raise CheckFailed("; ".join(problems))
    link_to_part = {obj.link_name(p): p for p in obj.parts}

    def scene_items(scene):
        items = []
        parents = scene.graph.transforms.parents
        for node in scene.graph.nodes_geometry:
            link = node
            while link not in link_to_part and link in parents:
                link = parents[link]
            if link not in link_to_part:
                raise CheckFailed(f"scene node {node!r} hangs under no part link")
            items.append((node, link_to_part[link]))
        return items

    stats = {"visual": PoseStats(tol), "collision": PoseStats(tol)}
    counts = {}
    for values in configs:
        posed = obj.pose(values)
        u.update_cfg({obj.joint_name(p): v for p, v in zip(obj.movable, values)})
        for kind, scene in (("visual", u.scene), ("collision", u.collision_scene)):
            items = scene_items(scene)
            counts[kind] = len(items)
            seen = {p["index"] for _, p in items}
            if seen != {p["index"] for p in obj.parts}:
                raise CheckFailed(f"{kind} scene covers parts {sorted(seen)}")
            for node, p in items:
                T, gname = scene.graph.get(node)
                v = np.asarray(scene.geometry[gname].vertices, dtype=np.float64) @ T[:3, :3].T + T[:3, 3]
                stats[kind].add(f"{config_str(values)} {p['name']} {kind} {node}", posed[p["index"]], v)
    vis = stats["visual"].summary("posed visual vertices")
    col = stats["collision"].summary("posed collision vertices")
    hint = ""
    if not col[0] and vis[0]:
        clash = obj_names_matching_links(obj)
        if clash:
            hint = (
                "yourdfpy builds each link's collision geometry in a temporary trimesh Scene whose base frame is the "
                "link name, and trimesh names the geometry node after the OBJ's `o` object name; the OBJ object names "
                f"{clash} equal their URDF link names, so the geometry lands on the link frame itself and the "
                "<collision><origin> offset is dropped. Fix: write an OBJ object name that differs from the link "
                "name (e.g. `o part_K_mesh`), or no `o` line."
            )
        else:
            hint = "visual agrees but collision does not: check the <collision><origin> offsets"
    elif not vis[0]:
        hint = "check the <visual><origin> offsets and joint origins/axes against parts.json"
    fx = f", {len(obj.fixed)} fixed joints" if obj.fixed else ""
    return combine(f"URDF.load ok ({counts['visual']} visual / {counts['collision']} collision meshes{fx}); ", [vis, col], hint)


def obj_names_matching_links(obj: ObjectFolder) -> list[str]:
    """OBJ `o NAME` lines whose NAME equals the URDF link name of that part."""
    out = []
    for p in obj.parts:
        try:
            for line in (obj.path / p["mesh"]).read_text(errors="replace").splitlines():
                if line.startswith("o ") and line[2:].strip() == obj.link_name(p):
                    out.append(f"{p['mesh']}: o {line[2:].strip()}")
        except OSError:
            pass
    return out


# ---- source: an imported asset's ground truth against the source URDF


def check_source(obj: ObjectFolder, configs: list[list[float]], tol: float) -> str:
    """An imported asset's ground truth (`art generate --assets`) moves as its
    source does: gt/source.json maps every part to its source links and joint
    (rest value, direction, frozen nested joints) and gives the similarity
    object_from_source. At each configuration, yourdfpy poses the *source*
    URDF (its own meshes, scales and origins) at the matching joint values;
    its visual vertices, mapped into the object frame, must equal `art pose`'s
    vertices of the ground truth part by part."""
    import yourdfpy

    src = json.loads((obj.path / "source.json").read_text())
    try:
        u = yourdfpy.URDF.load(src["urdf"], build_scene_graph=True, load_meshes=True)
    except Exception as e:
        raise CheckFailed(f"yourdfpy cannot load the source {src['urdf']}: {type(e).__name__}: {e}")
    sim = src["object_from_source"]
    rot, trans, scale = np.asarray(sim["rotation"]), np.asarray(sim["translation"]), float(sim["scale"])
    by_name = {p["name"]: p for p in obj.parts}
    link_part = {}
    for sp in src["parts"]:
        if sp["name"] not in by_name:
            raise CheckFailed(f"source.json names part {sp['name']!r}, which parts.json lacks")
        for link in sp["links"]:
            link_part[link] = by_name[sp["name"]]["index"]
    parents = u.scene.graph.transforms.parents
    stats = PoseStats(tol)
    for values in configs:
        posed = obj.pose(values)
        value_of = {p["name"]: v for p, v in zip(obj.movable, values)}
        cfg = {}
        for sp in src["parts"]:
            for name, frozen in sp["frozen"].items():
                cfg[name] = frozen
            if sp["joint"] is None:
                continue
            v = value_of[sp["name"]]
            if by_name[sp["name"]]["motion"] == "prismatic":
                v /= scale
            cfg[sp["joint"]] = sp["rest"] + sp["direction"] * v
        missing = sorted(set(u.actuated_joint_names) - set(cfg))
        if missing:
            raise CheckFailed(f"source joints {missing} belong to no part and are not frozen")
        u.update_cfg({n: cfg[n] for n in u.actuated_joint_names})
        points: dict[int, list[np.ndarray]] = {}
        for node in u.scene.graph.nodes_geometry:
            link = node
            while link not in link_part and link in parents:
                link = parents[link]
            if link not in link_part:
                raise CheckFailed(f"source scene node {node!r} hangs under no part's link")
            T, gname = u.scene.graph.get(node)
            v = np.asarray(u.scene.geometry[gname].vertices, dtype=np.float64) @ T[:3, :3].T + T[:3, 3]
            points.setdefault(link_part[link], []).append(scale * v @ rot.T + trans)
        for p in obj.parts:
            if p["index"] not in points:
                raise CheckFailed(f"the source has no visual geometry for part {p['name']}")
            stats.add(f"{config_str(values)} {p['name']}", posed[p["index"]], np.concatenate(points[p["index"]]))
    frozen = sum(len(sp["frozen"]) for sp in src["parts"])
    return combine(
        f"source {Path(src['urdf']).name}: {len(src['parts'])} parts, {frozen} frozen joints; ",
        [stats.summary("source visual vertices (yourdfpy, mapped by object_from_source) vs art pose")],
        "check the rest values, directions and object_from_source in source.json",
    )


# --------------------------------------------------------------------------


CHECKS = ["parts", "urdf", "obj", "mesh-volume", "glb", "gltf-validator", "mujoco", "viewer-pose", "pybullet", "yourdfpy", "source"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--art", required=True, help="path of the art binary (for `art pose`)")
    ap.add_argument("--object", action="append", required=True, type=Path, help="object folder (repeatable)")
    ap.add_argument("--configs", type=int, default=5, help="random joint configurations per object (default 5, plus the rest pose)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tol", type=float, default=1e-5, help="max point-set distance (object units)")
    ap.add_argument(
        "--pybullet-hull-tol",
        type=float,
        default=1e-3,
        help="tolerance for PyBullet's collision hull vertices (default 1e-3): PyBullet's hull "
        "construction moves some vertices by up to ~2e-4 x their distance from the link's centre of mass",
    )
    ap.add_argument("--node", default=os.environ.get("NODE", "node"), help="node executable for gltf-validator")
    ap.add_argument("--validator-modules", default=None, help="node_modules folder holding gltf-validator")
    ap.add_argument(
        "--pose-js",
        type=Path,
        default=Path(__file__).resolve().parent.parent / "crates" / "art-view" / "web" / "pose.js",
        help="the viewer's pose function (default: crates/art-view/web/pose.js)",
    )
    ap.add_argument("--skip", action="append", default=[], choices=CHECKS, help="skip a check (repeatable)")
    ap.add_argument("--require-glb", action="store_true", help="fail (not skip) when a folder has no object.glb")
    ap.add_argument("--json", type=Path, default=None, help="write all results as JSON here")
    ap.add_argument("--keep", action="store_true", help="keep the temporary pose folders")
    args = ap.parse_args(argv)

    art = shutil.which(args.art) or args.art
    if not os.access(art, os.X_OK):
        print(f"error: art binary {args.art!r} is not executable", file=sys.stderr)
        return 2
    art = os.path.abspath(art)
    report = Report()
    t0 = time.time()
    work = Path(tempfile.mkdtemp(prefix="art-interop-"))
    try:
        for i, folder in enumerate(args.object):
            label = folder.name
            try:
                obj = ObjectFolder(folder, art, work)
            except Exception as e:
                report.add(label, "parts", False, f"cannot read {folder}/parts.json: {type(e).__name__}: {e}")
                continue
            obj.label = label = label if [f.name for f in args.object].count(label) == 1 else f"{label}#{i}"
            configs = configurations(obj, args.configs, args.seed)
            tol = args.tol * obj.extent
            print(f"== {label} ({folder}): {len(obj.parts)} parts; configurations: " + ", ".join(config_str(c) for c in configs), flush=True)
            todo = {
                "parts": lambda: check_parts(obj),
                "urdf": lambda: check_urdf_contract(obj),
                "obj": lambda: check_obj(obj),
                "mesh-volume": lambda: check_mesh_volume(obj),
                "glb": lambda: check_glb(obj, configs, tol),
                "gltf-validator": lambda: check_validator(obj, args.node, args.validator_modules),
                "mujoco": lambda: check_mujoco(obj, configs, tol),
                "viewer-pose": lambda: check_viewer_pose(obj, configs, tol, args.node, args.pose_js),
                "pybullet": lambda: check_pybullet(obj, configs, tol, args.pybullet_hull_tol),
                "yourdfpy": lambda: check_yourdfpy(obj, configs, tol),
                "source": lambda: check_source(obj, configs, tol),
            }
            no_glb = not (obj.path / "object.glb").exists()
            no_report = not (obj.path / "mesh_report.json").exists()
            for name in CHECKS:
                if name in args.skip:
                    print(f"SKIP  {label}  {name}", flush=True)
                    continue
                if name in ("glb", "gltf-validator") and no_glb and not args.require_glb:
                    print(f"SKIP  {label}  {name}: no object.glb (ground-truth folders have none; --require-glb makes this a failure)", flush=True)
                    continue
                if name == "source" and not (obj.path / "source.json").exists():
                    print(f"SKIP  {label}  {name}: no source.json (not an imported asset)", flush=True)
                    continue
                if name == "mesh-volume" and no_report:
                    print(f"SKIP  {label}  {name}: no mesh_report.json (not a reconstruction)", flush=True)
                    continue
                run_check(report, label, name, todo[name])
    finally:
        if args.keep:
            print(f"(pose folders kept in {work})")
        else:
            shutil.rmtree(work, ignore_errors=True)
    if args.json:
        args.json.write_text(json.dumps({"results": report.results}, indent=2))
    fails = report.failures
    n = len(report.results)
    dt = time.time() - t0
    if fails:
        print(f"\ninterop: FAILED {len(fails)} of {n} checks ({dt:.1f}s):")
        for r in fails:
            first = r["detail"].split(" -- OVER TOLERANCE")[0].splitlines()[0]
            print(f"  {r['object']}  {r['check']}: {first[:300]}")
        return 1
    print(f"\ninterop: all {n} checks passed on {len(args.object)} object(s) ({dt:.1f}s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
