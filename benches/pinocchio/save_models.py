"""Parses the benches' URDFs with Pinocchio and saves each model as text for bench.cpp.

Usage: save_models.py URDF_DIR OUT_DIR
"""

import sys

import pinocchio as pin

ROBOTS = [("ur5", "ur5_robot.urdf"), ("panda", "panda.urdf")]


def main() -> None:
    urdf, out = sys.argv[1], sys.argv[2]
    for name, file in ROBOTS:
        model = pin.buildModelFromUrdf(f"{urdf}/{file}")
        model.saveToText(f"{out}/{name}.txt")
        print(f"{name}: nq {model.nq}, nv {model.nv}, {len(model.frames)} frames", file=sys.stderr)


if __name__ == "__main__":
    main()
