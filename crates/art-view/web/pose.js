// Joint poses of art's parts, as shared/FORMATS.md and art-core's
// kinematics::world_from_rest define them: a point x of a part's rest state
// is at
//   prismatic:  x + v·D
//   revolute:   O + R(D, v)(x − O)     (R: right-handed rotation by v radians)
//   static:     x
// for motion value v, unit axis D and pivot O. The viewer poses its meshes
// with these functions, and the interop test runs this same file under Node
// against MuJoCo's body poses of object.urdf.
"use strict";

const ArtPose = (() => {
  /** Row-major 3×3 rotation by `angle` radians about the unit `axis` (Rodrigues). */
  function rotation(axis, angle) {
    const n = Math.hypot(axis[0], axis[1], axis[2]) || 1;
    const [x, y, z] = [axis[0] / n, axis[1] / n, axis[2] / n];
    const c = Math.cos(angle), s = Math.sin(angle), k = 1 - c;
    return [
      c + x * x * k, x * y * k - z * s, x * z * k + y * s,
      y * x * k + z * s, c + y * y * k, y * z * k - x * s,
      z * x * k - y * s, z * y * k + x * s, c + z * z * k,
    ];
  }

  /** `{r, t}` with x ↦ r·x + t: where the part's rest-state points are at `value`. */
  function worldFromRest(part, value) {
    const identity = [1, 0, 0, 0, 1, 0, 0, 0, 1];
    if (part.motion === "prismatic") {
      const d = part.axis;
      return { r: identity, t: [d[0] * value, d[1] * value, d[2] * value] };
    }
    if (part.motion === "revolute") {
      const r = rotation(part.axis, value);
      const o = part.pivot;
      const ro = apply({ r, t: [0, 0, 0] }, o);
      return { r, t: [o[0] - ro[0], o[1] - ro[1], o[2] - ro[2]] };
    }
    return { r: identity, t: [0, 0, 0] };
  }

  /** The pose applied to a point. */
  function apply(pose, p) {
    const r = pose.r;
    return [
      r[0] * p[0] + r[1] * p[1] + r[2] * p[2] + pose.t[0],
      r[3] * p[0] + r[4] * p[1] + r[5] * p[2] + pose.t[1],
      r[6] * p[0] + r[7] * p[1] + r[8] * p[2] + pose.t[2],
    ];
  }

  /** The pose as a column-major 4×4 matrix (WebGL's layout). */
  function matrix(pose) {
    const r = pose.r, t = pose.t;
    return [
      r[0], r[3], r[6], 0,
      r[1], r[4], r[7], 0,
      r[2], r[5], r[8], 0,
      t[0], t[1], t[2], 1,
    ];
  }

  /** A slider's range for a part: its limits, widened to hold every observed value. */
  function range(part) {
    let lo = part.limits ? part.limits[0] : 0, hi = part.limits ? part.limits[1] : 0;
    for (const v of part.values) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!(hi > lo)) hi = lo + (part.motion === "revolute" ? Math.PI / 2 : 0.5);
    return [lo, hi];
  }

  return { rotation, worldFromRest, apply, matrix, range };
})();

if (typeof module !== "undefined") module.exports = ArtPose;
