"""The chain test's diagnosis of the usual input mistakes (issue 14): does it name the right one, and never blame a
healthy set?

For each mistake, seeded variants on three sets: the demo scene (graphcal.synthetic.make_scene, 12 images, 0.2 px
mark noise, exact robot poses; each variant a fresh scene, moving and stationary alternating) and two real sets
(visp_tutorial_eye_in_hand_2022, rct_test_set_10x10_eye_in_hand, loaded with examples/datasets/ manifests; each
variant a random 80 % subset of the images, at least 6, in pairing order). The plate poses are PnP of the detected
marks (the demo: of its synthetic marks), the robot poses as the set's files give them; each variant then makes one
mistake in them:

- ``tool_H_base``: every robot pose inverted; ``setup``: the other setup declared;
- ``robot unit``: the robot translations x 0.001 or x 1000 (m files declared mm, or the reverse);
- ``plate unit``: the plate poses' translations x 1000 or x 0.001 (what PnP gives for a plate in the wrong unit);
- ``plate size``: the plate poses' translations x f, f log-uniform within +-[5 %, 25 %] of 1 (a square size or
  mark distance off: PnP of a scaled plate is the same pose with its translation scaled); ``plate size 4.8 %``: f =
  25 / 26.2 (the issue's example, a 26.2 mm square declared 25 mm);
- ``radians as degrees``: the poses written as HALCON type-0 files with radians in the rotation fields;
- ``Euler order``: HALCON files whose values are of another Euler order than their type says (type 2 values as
  type 0, type 0 values as type 2, or KUKA's A, B, C as type 0);
- ``quaternion order``: quaternions written wxyz, declared xyzw;
- ``pairing shifted``: the robot poses rolled by one (either way) against the images; ``pairing reversed``;
- ``one bad pose``: one image's robot pose replaced by another image's, or moved by 5-20 deg and 20-100 mm;
- ``all poses equal``: every robot pose one image's.

Every run is offered the rotation readings a HALCON-pose-file set and a CSV-quaternion set would get
(graphcal.datasets.readings.halcon_readings of the poses written as type-0 files, quaternion_order_reading), the
healthy runs too: more chances to blame wrongly. A variant counts as right when the named mistake's code is the
variant's (and, for a bad pose, the image is the one changed), wrong when another is named, nothing when none is.

Healthy: every real set in ../shared/data (full, and 10 random 80 % subsets each) and 10 demo scenes, with the
number of runs blamed and the largest ratio any reading reached (the margin to RATIO).

    .venv/bin/python bench/diagnosis.py [--variants 10] [--data ../shared/data] [--quick]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
import zlib
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from _machine import cpu_model, git_state, load_average  # noqa: E402

from graphcal import explanations, mistakes  # noqa: E402
from graphcal.datasets import load_dataset  # noqa: E402
from graphcal.datasets.readings import halcon_readings, quaternion_order_reading  # noqa: E402
from graphcal.initialize import plate_poses  # noqa: E402
from graphcal.pose import invert, matrix_to_halcon_pose, pose_params_to_matrix  # noqa: E402
from graphcal.synthetic import make_scene  # noqa: E402
from graphcal.transforms import quaternion_wxyz_to_rotation, rotation_about_axis, rotation_to_quaternion_wxyz  # noqa: E402

MANIFESTS = REPO / "examples" / "datasets"
REAL_SETS = ("visp_tutorial_eye_in_hand_2022", "rct_test_set_10x10_eye_in_hand")


# ============================================================================================ the data
class Data:
    """One run's inputs: the setup declared, robot poses (M, 4, 4) and plate poses (M, 4, 4), metres; the raw
    HALCON values (M, 7) a pose file would hold."""

    def __init__(self, setup, base_H_tool, cam_H_cal, raw=None):
        self.setup = setup
        self.base_H_tool = np.asarray(base_H_tool, dtype=float)
        self.cam_H_cal = np.asarray(cam_H_cal, dtype=float)
        self.raw = raw if raw is not None else halcon_values(self.base_H_tool, 0)

    def with_(self, **kw):
        d = dict(setup=self.setup, base_H_tool=self.base_H_tool, cam_H_cal=self.cam_H_cal, raw=None)
        d.update(kw)
        return Data(**d)

    def readings(self):
        return [*halcon_readings(self.raw, "m"), quaternion_order_reading(self.base_H_tool, "xyzw")]


def halcon_values(poses, code: int) -> np.ndarray:
    return np.array([matrix_to_halcon_pose(h, code) for h in poses], dtype=float)


def from_values(values, code: int) -> np.ndarray:
    return np.array([pose_params_to_matrix(v[:6], code) for v in values])


def real_set(name: str, data_dir: Path) -> Data | None:
    folder = data_dir / name
    manifest = MANIFESTS / f"{name}.yaml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            ds = load_dataset(folder, manifest if manifest.is_file() else None)
            problem = ds.problem()
        except Exception as exc:  # noqa: BLE001 - reported as a row
            return exc
    return Data(problem.setup, problem.base_H_tool, plate_poses(problem))


def demo_scene(seed: int) -> Data:
    setup = "moving" if seed % 2 == 0 else "stationary"
    scene = make_scene(setup, num_images=12, pixel_noise=0.2, seed=1000 + seed)
    return Data(setup, scene.problem.base_H_tool, plate_poses(scene.problem))


def subset(data: Data, rng) -> Data:
    m = len(data.base_H_tool)
    k = max(6, round(0.8 * m))
    keep = np.sort(rng.choice(m, size=min(k, m), replace=False))
    return data.with_(base_H_tool=data.base_H_tool[keep], cam_H_cal=data.cam_H_cal[keep])


# ============================================================================================ the mistakes
def _scaled_translations(poses, factor):
    out = np.array(poses, dtype=float)
    out[:, :3, 3] *= factor
    return out


def m_inverted(d, rng):
    return d.with_(base_H_tool=np.array([invert(h) for h in d.base_H_tool])), ()


def m_setup(d, rng):
    return d.with_(setup="stationary" if d.setup == "moving" else "moving"), ()


def m_robot_unit(d, rng):
    return d.with_(base_H_tool=_scaled_translations(d.base_H_tool, 1e-3 if rng.random() < 0.5 else 1e3)), ()


def m_plate_unit(d, rng):
    return d.with_(cam_H_cal=_scaled_translations(d.cam_H_cal, 1e3 if rng.random() < 0.5 else 1e-3)), ()


def m_plate_size(d, rng):
    f = math.exp(rng.uniform(math.log(1.05), math.log(1.25))) ** rng.choice([-1, 1])
    return d.with_(cam_H_cal=_scaled_translations(d.cam_H_cal, f)), ()


def m_plate_size_issue(d, rng):
    return d.with_(cam_H_cal=_scaled_translations(d.cam_H_cal, 25.0 / 26.2)), ()


def m_radians(d, rng):
    raw = halcon_values(d.base_H_tool, 0)
    raw[:, 3:6] = np.radians(raw[:, 3:6])  # the user wrote radians where HALCON files hold degrees
    return d.with_(base_H_tool=from_values(raw, 0), raw=raw), ()


def m_euler(d, rng):
    kind = rng.integers(3)
    if kind == 0:  # type 2 values declared type 0
        raw = halcon_values(d.base_H_tool, 2)
        raw[:, 6] = 0
    elif kind == 1:  # type 0 values declared type 2
        raw = halcon_values(d.base_H_tool, 0)
        raw[:, 6] = 2
    else:  # KUKA A, B, C (R = Rz(A) Ry(B) Rx(C)) written as HALCON type 0's r1, r2, r3
        raw = halcon_values(d.base_H_tool, 2)
        raw[:, 3:6] = raw[:, 3:6][:, ::-1]
        raw[:, 6] = 0
    return d.with_(base_H_tool=from_values(raw, int(raw[0, 6])), raw=raw), ()


def m_quaternion(d, rng):
    out = []
    for h in d.base_H_tool:
        wxyz = rotation_to_quaternion_wxyz(h[:3, :3])  # written so, read as x y z w
        g = h.copy()
        g[:3, :3] = quaternion_wxyz_to_rotation(np.r_[wxyz[3], wxyz[:3]])
        out.append(g)
    return d.with_(base_H_tool=np.array(out)), ()


def m_shifted(d, rng):
    return d.with_(base_H_tool=np.roll(d.base_H_tool, int(rng.choice([-1, 1])), axis=0)), ()


def m_reversed(d, rng):
    return d.with_(base_H_tool=d.base_H_tool[::-1].copy()), ()


def m_bad_pose(d, rng):
    m = len(d.base_H_tool)
    k = int(rng.integers(m))
    poses = d.base_H_tool.copy()
    if rng.random() < 0.5:
        poses[k] = poses[(k + int(rng.integers(1, m))) % m]  # another image's pose file
    else:
        axis = rng.normal(size=3)
        delta = np.eye(4)
        delta[:3, :3] = rotation_about_axis(axis / np.linalg.norm(axis), math.radians(rng.uniform(5, 20)))
        direction = rng.normal(size=3)
        delta[:3, 3] = direction / np.linalg.norm(direction) * rng.uniform(0.02, 0.1)
        poses[k] = poses[k] @ delta
    return d.with_(base_H_tool=poses), (k,)


def m_equal(d, rng):
    k = int(rng.integers(len(d.base_H_tool)))
    return d.with_(base_H_tool=np.repeat(d.base_H_tool[k : k + 1], len(d.base_H_tool), axis=0)), ()


MISTAKES = [
    ("tool_H_base", "tool_H_base", m_inverted),
    ("wrong setup", "setup", m_setup),
    ("robot unit (m / mm)", "robot-unit", m_robot_unit),
    ("plate unit (m / mm)", "plate-unit", m_plate_unit),
    ("plate size 5-25 %", "plate-size", m_plate_size),
    ("plate size 4.8 % (25 for 26.2 mm)", "plate-size", m_plate_size_issue),
    ("radians as degrees", "angles-radians", m_radians),
    ("Euler order", "euler-order", m_euler),
    ("quaternion order", "quaternion-order", m_quaternion),
    ("pairing shifted", "pairing-shifted", m_shifted),
    ("pairing reversed", "pairing-reversed", m_reversed),
    ("one bad pose", "bad-pose", m_bad_pose),
    ("all poses equal", "poses-equal", m_equal),
]


def diagnose(d: Data):
    return mistakes.diagnose(d.setup, d.base_H_tool, d.cam_H_cal, readings=d.readings())


def largest_ratio(diagnosis) -> float:
    """The largest ratio any reading reached against the chain as given (1 when nothing was tested)."""
    given = diagnosis.given
    if given is None or not diagnosis.tested:
        return 1.0
    return max(max(e.ratios(given)) if e.stands_out else 1.0 for e in diagnosis.tested)


# ============================================================================================ the runs
def run_mistakes(sets: dict, variants: int, out, chosen):
    rows = []
    times = []
    for label, code, make in chosen:
        for set_name, base in sets.items():
            right = wrong = nothing = 0
            wrong_names = {}
            for v in range(variants):
                rng = np.random.default_rng(zlib.crc32(f"{label}/{set_name}/{v}".encode()))  # reproducible
                data = demo_scene(v) if base is None else subset(base, rng)
                bad, images = make(data, rng)
                t0 = time.perf_counter()
                dg = diagnose(bad)
                times.append(time.perf_counter() - t0)
                if dg.cause is None:
                    nothing += 1
                elif dg.cause.mistake == code and (not images or tuple(dg.cause.images) == images):
                    right += 1
                else:
                    wrong += 1
                    wrong_names[dg.cause.mistake] = wrong_names.get(dg.cause.mistake, 0) + 1
            rows.append((label, set_name, variants, right, wrong, nothing, wrong_names))
            out(
                f"| {label} | {set_name} | {variants} | {right} | {wrong} | {nothing} |"
                + (f" {', '.join(f'{k} x{n}' for k, n in wrong_names.items())}" if wrong_names else " |")
            )
    return rows, times


def run_plate_sizes(sets: dict, variants: int, out):
    """How often the plate's size is named, by how far off it is (half the variants larger, half smaller)."""
    percents = (3, 5, 8, 10, 15, 20, 25)
    out("| set | " + " | ".join(f"{p} %" for p in percents) + " |")
    out("|---|" + "---|" * len(percents))
    for set_name, base in sets.items():
        cells = []
        for percent in percents:
            right = 0
            for v in range(variants):
                rng = np.random.default_rng(zlib.crc32(f"size/{set_name}/{percent}/{v}".encode()))
                data = demo_scene(v) if base is None else subset(base, rng)
                f = (1 + percent / 100) ** (1 if v % 2 == 0 else -1)
                dg = diagnose(data.with_(cam_H_cal=_scaled_translations(data.cam_H_cal, f)))
                right += dg.cause is not None and dg.cause.mistake == "plate-size"
            cells.append(f"{right}/{variants}")
        out(f"| {set_name} | " + " | ".join(cells) + " |")


def run_healthy(data_dir: Path, variants: int, out, loaded: dict):
    rows = []
    for folder in sorted(p for p in data_dir.iterdir() if p.is_dir()):
        base = loaded.get(folder.name) or real_set(folder.name, data_dir)
        if not isinstance(base, Data):
            out(f"| {folder.name} | not loadable: {type(base).__name__}: {str(base)[:90]} | | |")
            continue
        runs = [base] + [subset(base, np.random.default_rng(7000 + k)) for k in range(variants)]
        diagnoses = [diagnose(d) for d in runs]
        blamed = [dg.cause.mistake for dg in diagnoses if dg.cause is not None]
        worst = max(largest_ratio(dg) for dg in diagnoses)
        closes = diagnoses[0].given.words() if diagnoses[0].given is not None else "?"
        rows.append((folder.name, len(runs), len(blamed)))
        out(
            f"| {folder.name} | {len(runs)} | {len(blamed)}{' (' + ', '.join(blamed) + ')' if blamed else ''} | "
            f"{closes} | {worst:.2f} |"
        )
    diagnoses = [diagnose(demo_scene(v)) for v in range(variants)]
    blamed = [dg.cause.mistake for dg in diagnoses if dg.cause is not None]
    worst = max(largest_ratio(dg) for dg in diagnoses)
    out(f"| demo (make_scene, 12 images) | {variants} | {len(blamed)} | {diagnoses[0].given.words()} | {worst:.2f} |")
    rows.append(("demo", variants, len(blamed)))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--variants", type=int, default=10)
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    parser.add_argument("--quick", action="store_true", help="3 variants, the demo only (a smoke test)")
    parser.add_argument("--only", metavar="TEXT", help="the mistakes whose label contains TEXT (no healthy sets)")
    args = parser.parse_args(argv)
    variants = 3 if args.quick else args.variants

    def out(line=""):
        print(line, flush=True)

    out(f"# bench/diagnosis.py: {time.strftime('%Y-%m-%d %H:%M')}, {cpu_model()}, load {load_average()}")
    out(f"# {git_state()}")
    out(
        f"# criterion: RATIO {explanations.RATIO}, GUARD {explanations.GUARD}, LEAD {explanations.LEAD}, OUTLIER "
        f"{explanations.OUTLIER}, floors {math.degrees(explanations.ROTATION_FLOOR):.3g} deg / "
        f"{1e3 * explanations.TRANSLATION_FLOOR:.3g} mm"
    )
    sets: dict = {"demo": None}
    if not args.quick:
        for name in REAL_SETS:
            loaded = real_set(name, args.data)
            if isinstance(loaded, Data):
                sets[name] = loaded
            else:
                out(f"# {name}: not loaded ({loaded})")
    t0 = time.perf_counter()
    out()
    out("| mistake | set | variants | right cause | wrong cause | nothing named | wrong ones |")
    out("|---|---|---|---|---|---|---|")
    chosen = [m for m in MISTAKES if args.only is None or args.only in m[0]]
    rows, times = run_mistakes(sets, variants, out, chosen)
    if not args.quick and args.only is None:
        out()
        out("Plate size named, by how far the declared size is off (right cause / variants):")
        out()
        run_plate_sizes(sets, variants, out)
        out()
        out(
            "| healthy set | runs (full + subsets) | blamed | closes as given (full set) | largest ratio of a reading |"
        )
        out("|---|---|---|---|---|")
        run_healthy(args.data, variants, out, {k: v for k, v in sets.items() if v is not None})
    below = [r for r in rows if r[3] < 0.9 * r[2]]
    out()
    out(
        f"# {len(rows)} rows; right cause in >= 90 % of the variants: {len(rows) - len(below)} of {len(rows)}"
        + (f" (below: {', '.join(f'{r[0]} on {r[1]} {r[3]}/{r[2]}' for r in below)})" if below else "")
    )
    out(
        f"# diagnosis time per run: median {1e3 * np.median(times):.0f} ms, max {1e3 * max(times):.0f} ms; "
        f"total {time.perf_counter() - t0:.0f} s; load {load_average()}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
