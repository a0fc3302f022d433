"""Per-call cost of rac's Python bindings on ur5 (RNEA, the task-space bundle), beside
Pinocchio's Python binding when `pin` is installed. Run with the venv of `ci.sh`:

    target/python-venv/bin/python crates/python/bench.py

Prints medians of 7 repeats of 20 000 calls (µs per call). A measurement, not a test.
"""

import pathlib
import timeit

import numpy as np

import rac

ROOT = pathlib.Path(__file__).resolve().parents[2]
URDF = ROOT / "tests" / "reference" / "urdf" / "ur5_robot.urdf"
N, REPEAT = 20_000, 7


def per_call(f):
    return 1e6 * min(timeit.repeat(f, number=N, repeat=REPEAT)) / N


def main():
    rng = np.random.default_rng(1)
    m = rac.Model.from_urdf(str(URDF))
    q, v, a = (rng.uniform(-1, 1, m.nv) for _ in range(3))
    tip = "ee_link" if "ee_link" in m.frame_names else m.frame_names[-1]
    rows = [
        ("rnea", per_call(lambda: m.rnea(q, v, a))),
        ("task-space bundle", per_call(lambda: m.task_space(q, v, tip))),
    ]
    try:
        import pinocchio as pin
    except ImportError:
        pin = None
    if pin is not None:
        pm = pin.buildModelFromUrdf(str(URDF))
        pd = pm.createData()
        fid = pm.getFrameId(tip)

        def pin_bundle():
            pin.computeAllTerms(pm, pd, q, v)
            pin.updateFramePlacements(pm, pd)
            j = pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)
            ji = np.linalg.inv(j)
            return ji.T @ pd.M @ ji

        rows[0] += (per_call(lambda: pin.rnea(pm, pd, q, v, a)),)
        rows[1] += (per_call(pin_bundle),)
    print(f"{'ur5, µs per call':<22} {'rac':>8} {'pinocchio':>10}")
    for r in rows:
        pin_col = f"{r[2]:>10.2f}" if len(r) > 2 else f"{'—':>10}"
        print(f"{r[0]:<22} {r[1]:>8.2f} {pin_col}")


if __name__ == "__main__":
    main()
