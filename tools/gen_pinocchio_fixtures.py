#!/usr/bin/env python3
"""Writes Pinocchio reference values for the project's Panda URDF as a committed JSON fixture.

The Rust kinematics/dynamics tests in robot-model compare against this file, so they never need
Python. Regenerate it only when the URDF changes (the fixture records the URDF's SHA-256 so a
stale fixture can be detected).

Run from the repository root:  python3 tools/gen_pinocchio_fixtures.py
Needs the packages pinned in tools/requirements.txt (pip install -r tools/requirements.txt).

Model: pin.buildModelFromUrdf(urdf) only (kinematics + inertials; no collision geometry, whose
package:// meshes are not needed here). Base = world = panda_link0, gravity (0, 0, -9.81).

Samples:
  * 25 random samples from np.random.default_rng(SEED). For each sample, in this order, draw
      q   = rng.uniform(lowerPositionLimit, upperPositionLimit)   (7 values)
      dq  = rng.uniform(-velocityLimit, velocityLimit)            (7 values)
      ddq = rng.uniform(-5, 5, 7)                                  (rad/s^2)
    named "random_<i>", i = 0..24.
  * one extra sample "sanity": q = (0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4), dq = ddq = 0.

Per sample (all matrices are row-major nested lists):
  q, dq, ddq        inputs (7)
  frames.<name>     for each of FRAMES:
      pose          4x4 homogeneous transform of the frame in the world frame (data.oMf after
                    forwardKinematics + updateFramePlacements)
      jacobian      6x7 frame Jacobian, ReferenceFrame.LOCAL_WORLD_ALIGNED (origin velocity of
                    the frame and angular velocity, both in world axes), rows vx vy vz wx wy wz
  mass_matrix       7x7 M(q) from pin.crba, upper triangle mirrored into the lower triangle
  gravity           g(q) = pin.computeGeneralizedGravity
  coriolis          C(q, dq) dq = pin.rnea(q, dq, 0) - g(q)
  rnea              tau = pin.rnea(q, dq, ddq) (full inverse dynamics, gravity included)
  aba               pin.aba(q, dq, tau) with tau = the rnea value above (should equal ddq)

Floats are written with Python's repr (shortest round-trip representation), so values parse
back bit-exactly as f64.
"""
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

REPO_ROOT = Path(__file__).resolve().parent.parent
GENERATOR = "tools/gen_pinocchio_fixtures.py"
URDF_REL = "robot-model/assets/avatar_panda/urdf/panda.urdf"
OUTPUT_REL = "robot-model/tests/fixtures/pinocchio_panda.json"

SEED = 20261213
N_RANDOM = 25
DDQ_MAX = 5.0  # rad/s^2
GRAVITY = (0.0, 0.0, -9.81)
FRAMES = ["panda_link8", "panda_link4", "panda_link7"]
SANITY_Q = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)


def to_list(a):
    """numpy vector/matrix -> (nested) list of plain Python floats, row-major."""
    a = np.asarray(a, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError("non-finite value in fixture data")
    if a.ndim == 1:
        return [float(x) for x in a]
    return [[float(x) for x in row] for row in a]


def load_model(urdf_path):
    model = pin.buildModelFromUrdf(str(urdf_path))
    model.gravity = pin.Motion(np.array(GRAVITY), np.zeros(3))
    assert model.nq == 7 and model.nv == 7, (model.nq, model.nv)
    return model


def compute_sample(model, data, name, q, dq, ddq):
    """All reference quantities for one (q, dq, ddq)."""
    q, dq, ddq = (np.asarray(x, dtype=float).copy() for x in (q, dq, ddq))
    zeros = np.zeros(model.nv)

    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    frames = {}
    for frame_name in FRAMES:
        fid = model.getFrameId(frame_name)
        pose = data.oMf[fid].homogeneous.copy()
        jac = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).copy()
        assert pose.shape == (4, 4) and jac.shape == (6, 7)
        frames[frame_name] = {"pose": to_list(pose), "jacobian": to_list(jac)}

    m_upper = np.triu(pin.crba(model, data, q))  # crba fills only the upper triangle
    mass = m_upper + np.triu(m_upper, 1).T

    gravity = pin.computeGeneralizedGravity(model, data, q).copy()
    coriolis = pin.rnea(model, data, q, dq, zeros).copy() - gravity
    tau = pin.rnea(model, data, q, dq, ddq).copy()
    ddq_aba = pin.aba(model, data, q, dq, tau).copy()

    return {
        "name": name,
        "q": to_list(q),
        "dq": to_list(dq),
        "ddq": to_list(ddq),
        "frames": frames,
        "mass_matrix": to_list(mass),
        "gravity": to_list(gravity),
        "coriolis": to_list(coriolis),
        "rnea": to_list(tau),
        "aba": to_list(ddq_aba),
    }


def dump_json(obj, indent=0):
    """JSON with one line per innermost list of numbers (a vector or a matrix row).

    Keeps the fixture diff-friendly and small; float formatting is json's (repr, round-trip).
    """
    pad, inner = "  " * indent, "  " * (indent + 1)
    if isinstance(obj, dict):
        items = [f"{inner}{json.dumps(k)}: {dump_json(v, indent + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list) and obj and all(isinstance(x, (dict, list)) for x in obj):
        items = [inner + dump_json(v, indent + 1) for v in obj]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(obj, allow_nan=False)


def check(model, samples):
    """Self-checks printed for the human running the script; nothing here is stored."""
    worst_asym, worst_aba, min_eig = 0.0, 0.0, math.inf
    for s in samples:
        m = np.array(s["mass_matrix"])
        worst_asym = max(worst_asym, float(np.max(np.abs(m - m.T))))
        np.linalg.cholesky(m)  # raises if not positive definite
        min_eig = min(min_eig, float(np.min(np.linalg.eigvalsh(m))))
        worst_aba = max(worst_aba, float(np.max(np.abs(np.array(s["aba"]) - np.array(s["ddq"])))))
        q = np.array(s["q"])
        assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
        assert np.all(np.abs(np.array(s["dq"])) <= model.velocityLimit)
    print(f"mass matrix: max |M - M^T| = {worst_asym:.3e}, Cholesky ok in all {len(samples)} "
          f"samples, smallest eigenvalue = {min_eig:.6g}")
    print(f"aba vs ddq: max abs error = {worst_aba:.3e}")
    if worst_aba > 1e-9:
        sys.exit(f"aba does not reproduce ddq to 1e-9 (error {worst_aba:.3e})")


def main():
    urdf_path = REPO_ROOT / URDF_REL
    out_path = REPO_ROOT / OUTPUT_REL
    model = load_model(urdf_path)
    data = model.createData()

    rng = np.random.default_rng(SEED)
    samples = []
    for i in range(N_RANDOM):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        dq = rng.uniform(-model.velocityLimit, model.velocityLimit)
        ddq = rng.uniform(-DDQ_MAX, DDQ_MAX, model.nv)
        samples.append(compute_sample(model, data, f"random_{i}", q, dq, ddq))

    zeros = np.zeros(model.nv)
    sanity = compute_sample(model, data, "sanity", np.array(SANITY_Q), zeros, zeros)
    samples.append(sanity)
    flange = np.array(sanity["frames"]["panda_link8"]["pose"])[:3, 3]
    print("sanity sample: panda_link8 (flange) position in world = "
          f"({flange[0]:.6f}, {flange[1]:.6f}, {flange[2]:.6f})  [REFERENCE: about (0.307, 0, 0.590)]")

    check(model, samples)

    fixture = {
        "generator": GENERATOR,
        "pinocchio_version": pin.__version__,
        "numpy_version": np.__version__,
        "seed": SEED,
        "urdf": URDF_REL,
        "urdf_sha256": hashlib.sha256(urdf_path.read_bytes()).hexdigest(),
        "gravity": list(GRAVITY),
        "frames": FRAMES,
        "samples": samples,
    }
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(dump_json(fixture) + "\n")
    print(f"wrote {OUTPUT_REL} ({out_path.stat().st_size} bytes, {len(samples)} samples)")


if __name__ == "__main__":
    main()
