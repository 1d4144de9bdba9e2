"""Real image sets: leave-one-image-out prediction under the three models of issue 8, and the default model.

For every image set in ../shared/data: leave-one-image-out RMS (pixels) with exact robot poses
(``model='pixel-noise'``; the default until issue 13), with noisy robot poses (errors in variables, the robot's
noise estimated), with the intrinsics refined in the graph, and with the default (``model='auto'``: the data
choose, issue 13; each fold chooses again), next to OpenCV PARK on the same marks. The estimated robot noise is
printed too, so a reader can see what the noisy-robot model did with the data.

    .venv/bin/python bench/real_data_models.py [--data ../shared/data]

Each set is loaded with its shipped manifest, examples/datasets/<set name>.yaml.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from graphcal.calibration import calibrate  # noqa: E402
from graphcal.datasets import load_dataset  # noqa: E402
from graphcal.errors import GraphcalError, GraphcalWarning  # noqa: E402
from graphcal.validation import leave_one_out  # noqa: E402

IMAGE_SETS = (
    "visp_tutorial_eye_in_hand_2022",
    "rct_test_set_10x10_eye_in_hand",
    "rct_test_set_charuco_static_camera",
    "visp_franka_eye_in_hand_2025",
    "visp_franka_eye_to_hand_2025",
)

MODELS = {
    "exact robot": {"model": "pixel-noise"},
    "noisy robot": {"estimate_robot_noise": True},
    "refined intrinsics": {"refine_intrinsics": True},
    "default": {},
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(REPO.parent / "shared" / "data"))
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", GraphcalWarning)
    print(
        "| set | images | PARK LOO px | "
        + " | ".join(f"{m} LOO px" for m in MODELS)
        + " | estimated robot noise | time s |"
    )
    print("|---|---|---|" + "---|" * len(MODELS) + "---|---|")
    for name in IMAGE_SETS:
        folder = Path(args.data) / name
        if not folder.is_dir():
            print(f"| {name} | missing |" + " |" * (len(MODELS) + 3))
            continue
        t0 = time.perf_counter()
        problem = load_dataset(folder, manifest=REPO / "examples" / "datasets" / f"{name}.yaml").problem()
        park = leave_one_out(problem, method="opencv-park").rms
        cells = []
        for options in MODELS.values():
            try:
                cells.append(f"{leave_one_out(problem, **options).rms:.3f}")
            except GraphcalError as exc:
                cells.append(f"error: {type(exc).__name__}")
        noisy = calibrate(problem, estimate_robot_noise=True).robot_noise
        noise = f"{math.degrees(noisy.rotation_sigma):.3g} deg, {1000 * noisy.translation_sigma:.3g} mm"
        print(
            f"| {name} | {problem.num_images} | {park:.3f} | "
            + " | ".join(cells)
            + f" | {noise} | {time.perf_counter() - t0:.1f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
