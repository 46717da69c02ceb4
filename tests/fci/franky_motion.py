"""The real libfranka against the simulator's FCI endpoint (tests/tests/fci.rs).

franky-control 2.0.0 bundles libfranka 0.21.2 (robot server version 10). This connects to the
arm at argv[1] (port 1337, as franky always does), fetches the robot model, and moves every joint
by a tenth of a radian with a JointMotion (libfranka's joint position interface under the robot's
joint impedance controller), then back. Prints one JSON line: what it measured, or the libfranka
exception that stopped it (exit 1).
"""
import json
import sys
import time

import franky


def main() -> int:
    host = sys.argv[1]
    out = {"host": host}
    try:
        # libfranka refuses a kernel without PREEMPT_RT unless told to ignore it.
        robot = franky.Robot(host, realtime_config=franky.RealtimeConfig.Ignore)
        robot.relative_dynamics_factor = 0.1
        out["urdf_bytes"] = len(robot.model_urdf)
        q0 = list(robot.current_joint_state.position)
        target = [q + (0.1 if i % 2 == 0 else -0.1) for i, q in enumerate(q0)]
        t0 = time.monotonic()
        robot.move(franky.JointMotion(target))
        out["motion_s"] = time.monotonic() - t0
        q1 = list(robot.current_joint_state.position)
        out["max_error_rad"] = max(abs(a - b) for a, b in zip(q1, target))
        robot.move(franky.JointMotion(q0))
        q2 = list(robot.current_joint_state.position)
        out["max_error_back_rad"] = max(abs(a - b) for a, b in zip(q2, q0))
        out["has_errors"] = bool(robot.has_errors)
    except Exception as e:  # libfranka's ControlException, NetworkException, ...
        out["error"] = f"{type(e).__name__}: {e}"
        print(json.dumps(out), flush=True)
        return 1
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
