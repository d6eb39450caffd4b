"""One small 3D batch on the backend named on the command line, its results saved to a file:
run by ``test_gpu.py`` once on the GPU and once on the CPU (Taichi keeps one backend per
process, so each runs in its own).

    python tests/gpu_case.py gpu|cpu OUT.npz
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from test_solver_3d import _bridge, _profiles, _train  # noqa: E402

from tbi_taichi.solver.backend import init  # noqa: E402
from tbi_taichi.solver.interhistory import BatchRequest, solve_batch  # noqa: E402


def main() -> None:
    backend = init(sys.argv[1], "f64")
    bridge = _bridge(2.5)
    train = _train(cars=3)
    profiles = _profiles(bridge, seed=4)
    speeds = np.array([230.0, 300.0, 370.0]) / 3.6
    res = solve_batch(BatchRequest(train=train, bridge=bridge, profiles=profiles, speeds=speeds,
                                   profile_of=np.zeros(speeds.size, int), time_step=1e-3, approach_length=30.0,
                                   history_cars=[0, 2], history_wheelsets=[0, 5]), backend)
    np.savez(sys.argv[2], arch=backend.arch, iterations=res.iterations, deck_peak=res.deck_peak,
             carbody_acc_max=res.carbody_acc_max, wheel_force_max=res.wheel_force_max,
             unloading_max=res.unloading_max, derailment_max=res.derailment_max,
             wheelset_lateral_max=res.wheelset_lateral_max, deck_acc=res.deck_acc, wheel_force=res.wheel_force,
             carbody_acc=res.carbody_acc)


if __name__ == "__main__":
    main()
