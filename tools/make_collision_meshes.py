#!/usr/bin/env python3
"""Writes simplified Panda collision meshes: robot-model/assets/avatar_panda/meshes/collision/link{0..7}.obj.

Each link's mesh is a union of a few capsules (a cylinder with hemispherical caps), written as
separate closed triangle shells in one OBJ file, in that link's frame (the modified-DH frame,
which is also the URDF link frame of tools/make_panda_urdf.py), in metres. Link 8, the flange,
has no mesh.

The capsules follow franka_description's self-collision capsules (franka_ros,
franka_description/robots/common/franka_arm.xacro), widened with joint housings and connecting
pieces so that the union covers each link's body plausibly: the planner ray-casts against these
meshes to decide whether an arm hides a point on the paper, so they should neither leave large
parts of the arm out nor reach far beyond it.

Run from the repository root:  python3 tools/make_collision_meshes.py [--check]
--check also prints forward kinematics at the Panda's ready pose q = (0, -pi/4, 0, -3pi/4, 0,
pi/2, pi/4): the world position of every link origin and capsule end, and each capsule end's
distance from the chain of joint origins. It needs only the standard library; the output is
committed.
"""
import argparse
import math
from pathlib import Path

import sys

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_panda_urdf import DH, PI  # noqa: E402  (the one copy of the kinematics)

READY = (0.0, -PI / 4, 0.0, -3 * PI / 4, 0.0, PI / 2, PI / 4)

# Capsules per link, in the link frame: (p0, p1, radius, what it covers). Joint i+1's axis is
# link i+1's z axis; in link i's frame that is (0, -sin(alpha), cos(alpha)) of row i+1.
_D45 = math.sqrt(0.5)
CAPSULES = {
    0: [
        ((0.0, 0.0, 0.03), (0.0, 0.0, 0.15), 0.07, "base under joint 1"),
        ((-0.09, 0.0, 0.05), (0.0, 0.0, 0.05), 0.06, "rear of the base"),
    ],
    1: [
        ((0.0, 0.0, -0.283), (0.0, 0.0, -0.05), 0.06, "column from the base top to joint 2"),
        ((0.0, -0.06, 0.0), (0.0, 0.06, 0.0), 0.06, "joint 2 housing (joint 2 axis: link1 +y)"),
    ],
    2: [
        ((0.0, 0.0, -0.06), (0.0, 0.0, 0.06), 0.06, "joint 2 housing"),
        ((0.0, -0.05, 0.0), (0.0, -0.2, 0.0), 0.06, "upper arm toward joint 3 (link3 origin at y = -0.316)"),
    ],
    3: [
        ((0.0, 0.0, -0.2), (0.0, 0.0, -0.06), 0.06, "upper arm toward the elbow"),
        ((0.0825, 0.06, 0.0), (0.0825, -0.06, 0.0), 0.06, "joint 4 housing (joint 4 axis: link3 -y)"),
    ],
    4: [
        ((0.0, 0.0, -0.06), (0.0, 0.0, 0.06), 0.06, "joint 4 housing"),
        ((-0.04, 0.05, 0.0), (-0.0825, 0.12, 0.0), 0.055, "forearm start toward joint 5 (link5 origin at (-0.0825, 0.384, 0))"),
    ],
    5: [
        ((0.0, 0.0, -0.31), (0.0, 0.0, -0.2), 0.06, "forearm body near the elbow"),
        ((0.0, 0.08, -0.22), (0.0, 0.08, -0.04), 0.03, "offset forearm strut to the wrist"),
        ((0.0, -0.01, 0.0), (0.0, 0.08, 0.0), 0.05, "joint 6 housing, stator side (joint 6 axis: link5 -y)"),
    ],
    6: [
        ((0.0, 0.0, -0.05), (0.0, 0.0, 0.02), 0.05, "joint 6 housing"),
        ((0.0, 0.0, 0.0), (0.088, 0.0, 0.0), 0.045, "wrist arm to joint 7 (link7 origin at (0.088, 0, 0))"),
    ],
    7: [
        ((0.0, 0.0, -0.05), (0.0, 0.0, 0.075), 0.045, "joint 7 housing down to the flange (z = 0.107)"),
        ((0.055 * _D45, 0.055 * _D45, 0.082), (0.065 * _D45, 0.065 * _D45, 0.082), 0.03, "connector bump at 45 deg"),
    ],
}
SEGMENTS = 16  # vertices around each capsule's axis
CAP_RINGS = 3  # latitude bands per hemispherical cap
OUT_DIR = Path(__file__).resolve().parent.parent / "robot-model/assets/avatar_panda/meshes/collision"


# ---------------------------------------------------------------- small vector helpers
def add(a, b):
    return tuple(x + y for x, y in zip(a, b))


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def mul(a, s):
    return tuple(x * s for x in a)


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a):
    return math.sqrt(dot(a, a))


def closest_on_segment(p, a, b):
    ab = sub(b, a)
    t = 0.0 if dot(ab, ab) == 0.0 else max(0.0, min(1.0, dot(sub(p, a), ab) / dot(ab, ab)))
    return add(a, mul(ab, t))


# ---------------------------------------------------------------- capsule mesh
def capsule(p0, p1, r, segments=SEGMENTS, cap_rings=CAP_RINGS):
    """A closed capsule mesh around segment p0-p1: (vertices, triangles), 0-based indices,
    counter-clockwise seen from outside. 2 + 2 * cap_rings * segments vertices,
    4 * cap_rings * segments triangles."""
    axis = sub(p1, p0)
    length = norm(axis)
    if length == 0.0:
        raise ValueError("capsule ends coincide; use a sphere")
    u = mul(axis, 1.0 / length)
    # (e1, e2, u) right-handed, so increasing angle runs counter-clockwise seen from +u.
    helper = (1.0, 0.0, 0.0) if abs(u[0]) < 0.9 else (0.0, 1.0, 0.0)
    e1 = cross(helper, u)
    e1 = mul(e1, 1.0 / norm(e1))
    e2 = cross(u, e1)

    def ring(centre, radius):
        return [
            add(centre, add(mul(e1, radius * math.cos(2 * PI * j / segments)), mul(e2, radius * math.sin(2 * PI * j / segments))))
            for j in range(segments)
        ]

    vertices = [sub(p0, mul(u, r))]  # bottom pole
    rings = []  # from the bottom pole to the top pole; the 2 equators bound the cylinder
    for k in range(1, cap_rings + 1):  # bottom cap, polar angle measured from the bottom pole
        phi = (PI / 2) * k / cap_rings
        rings.append(ring(sub(p0, mul(u, r * math.cos(phi))), r * math.sin(phi)))
    for k in range(cap_rings, 0, -1):  # top cap, from its equator to the top pole
        phi = (PI / 2) * k / cap_rings
        rings.append(ring(add(p1, mul(u, r * math.cos(phi))), r * math.sin(phi)))
    for rg in rings:
        vertices.extend(rg)
    top = len(vertices)
    vertices.append(add(p1, mul(u, r)))  # top pole

    def at(k, j):
        return 1 + k * segments + j % segments

    triangles = []
    for j in range(segments):
        triangles.append((0, at(0, j + 1), at(0, j)))
        for k in range(len(rings) - 1):  # band between ring k (lower) and ring k + 1 (upper)
            triangles.append((at(k + 1, j), at(k, j), at(k, j + 1)))
            triangles.append((at(k + 1, j), at(k, j + 1), at(k + 1, j + 1)))
        triangles.append((top, at(len(rings) - 1, j), at(len(rings) - 1, j + 1)))
    return vertices, triangles


def check_shell(vertices, triangles, p0, p1, r):
    """Asserts the shell is closed, consistently oriented, outward and of plausible volume."""
    directed = {}
    for a, b, c in triangles:
        for e in ((a, b), (b, c), (c, a)):
            directed[e] = directed.get(e, 0) + 1
    assert all(n == 1 and directed.get((b, a)) == 1 for (a, b), n in directed.items()), "shell not closed"
    volume = 0.0
    for a, b, c in triangles:
        pa, pb, pc = vertices[a], vertices[b], vertices[c]
        volume += dot(pa, cross(pb, pc)) / 6.0
        normal = cross(sub(pb, pa), sub(pc, pa))
        centroid = mul(add(add(pa, pb), pc), 1.0 / 3.0)
        assert dot(normal, sub(centroid, closest_on_segment(centroid, p0, p1))) > 0.0, "triangle faces inward"
    exact = PI * r * r * norm(sub(p1, p0)) + 4.0 / 3.0 * PI * r**3
    assert 0.85 * exact < volume < exact, (volume, exact)
    return volume


def fmt(x):
    s = f"{x:.6f}"
    return "0.000000" if s == "-0.000000" else s


def link_mesh(link):
    vertices, triangles = [], []
    for p0, p1, r, _ in CAPSULES[link]:
        v, t = capsule(p0, p1, r)
        check_shell(v, t, p0, p1, r)
        base = len(vertices)
        vertices.extend(v)
        triangles.extend(tuple(i + base for i in tri) for tri in t)
    return vertices, triangles


def write_obj(link, path):
    vertices, triangles = link_mesh(link)
    lines = [
        "# Generated by tools/make_collision_meshes.py. Do not edit.",
        f"# panda_link{link} collision mesh: {len(CAPSULES[link])} capsules as separate closed shells,",
        f"# in the link{link} frame (modified DH), metres; {len(vertices)} vertices, {len(triangles)} triangles,",
        "# counter-clockwise seen from outside.",
    ]
    for n, (p0, p1, r, what) in enumerate(CAPSULES[link], 1):
        lines.append(f"# capsule {n}: ({', '.join(fmt(c) for c in p0)}) -> ({', '.join(fmt(c) for c in p1)}), r {fmt(r)}: {what}")
    lines.append(f"o panda_link{link}")
    lines.extend(f"v {fmt(x)} {fmt(y)} {fmt(z)}" for x, y, z in vertices)
    lines.extend(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles)
    path.write_text("\n".join(lines) + "\n")
    return len(triangles)


# ---------------------------------------------------------------- forward kinematics check
def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def dh(a, d, alpha, theta):
    """Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return [
        [ct, -st, 0.0, a],
        [st * ca, ct * ca, -sa, -d * sa],
        [st * sa, ct * sa, ca, d * ca],
        [0.0, 0.0, 0.0, 1.0],
    ]


def apply(t, p):
    return tuple(sum(t[i][k] * p[k] for k in range(3)) + t[i][3] for i in range(3))


def link_poses(q):
    """World poses of link0 .. link7 and the flange (link8)."""
    poses = [[[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]]
    for i, (a, d, alpha) in enumerate(DH):
        poses.append(mat_mul(poses[-1], dh(a, d, alpha, q[i] if i < 7 else 0.0)))
    return poses


def check_kinematics(q):
    poses = link_poses(q)
    origins = [apply(t, (0.0, 0.0, 0.0)) for t in poses]
    chain = list(zip(origins, origins[1:]))

    def v3(p):
        return "(" + ", ".join(f"{c:+.3f}" for c in p) + ")"

    print(f"forward kinematics at q = ({', '.join(f'{x:+.4f}' for x in q)})")
    for i, o in enumerate(origins):
        print(f"  link{i} origin {v3(o)}" + ("  (flange)" if i == 8 else ""))
    for i in range(1, 7):
        # Joint i+1's axis (link i+1's z) expressed in link i's frame.
        alpha = DH[i][2]
        print(f"  joint {i + 1} axis in link{i}: (+0, {-math.sin(alpha):+.0f}, {math.cos(alpha):+.0f})")
    worst = 0.0
    for link, capsules in CAPSULES.items():
        for n, (p0, p1, r, what) in enumerate(capsules, 1):
            ends = [apply(poses[link], p) for p in (p0, p1)]
            dists = []
            for e in ends:
                d, seg = min((norm(sub(e, closest_on_segment(e, a, b))), s) for s, (a, b) in enumerate(chain))
                dists.append((d, seg))
                worst = max(worst, d)
            print(
                f"  link{link} capsule {n} r {r:.3f}: {v3(ends[0])} -> {v3(ends[1])}; "
                f"off-chain {dists[0][0]:.3f} (seg {dists[0][1]}->{dists[0][1] + 1}), "
                f"{dists[1][0]:.3f} (seg {dists[1][1]}->{dists[1][1] + 1})  [{what}]"
            )
    print(f"  largest capsule-end distance from the joint-origin chain: {worst:.3f} m")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="print forward kinematics at the ready pose")
    args = parser.parse_args()
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    for link in sorted(CAPSULES):
        path = OUT_DIR / f"link{link}.obj"
        count = write_obj(link, path)
        print(f"wrote {path.relative_to(OUT_DIR.parents[4])}: {count} triangles")
    if args.check:
        check_kinematics(READY)


if __name__ == "__main__":
    main()
