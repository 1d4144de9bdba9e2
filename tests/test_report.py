"""The report: one file, its SVG figures inline and well-formed, one overlay per image, warnings in plain words.

What the figures show is checked in tests/test_report_figures.py."""

from __future__ import annotations

import base64
import re
import warnings
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest

from graphcal import Diagnostic, calibrate
from graphcal.errors import GraphcalWarning
from graphcal.problem import HandEyeProblem, Observation, PoseObservation
from graphcal.report import plain_warnings, pose_table, write_report
from graphcal.synthetic import make_scene


def _decode(data: bytes):
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img is not None, "does not decode as an image"
    assert img.shape[0] > 100 and img.shape[1] > 100
    return img


def _embedded(html: str, kind: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(rf'src="data:image/{kind};base64,([A-Za-z0-9+/=]+)"', html)]


def _references(html: str) -> list[str]:
    """Every address the page refers to: src, href and CSS url()."""
    return re.findall(r'(?:src|href)="([^"]*)"', html) + re.findall(r"url\(([^)]*)\)", html)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_report_is_one_file_embedding_every_figure_once_and_one_jpeg_per_image(setup, tmp_path):
    scene = make_scene(setup, num_images=5, seed=4)
    result = calibrate(scene.problem)
    images = [np.full((1024, 1280), 90, np.uint8), None, None, None, None]  # one image given, four without
    files = write_report(
        tmp_path,
        result,
        scene.problem,
        images=images,
        truth=scene.truth,
        image_names=[f"shot-{i}.png" for i in range(5)],
    )
    assert files.html == tmp_path / "report.html"
    assert [p for p in tmp_path.rglob("*")] == [files.html]  # nothing else written: the page is the report
    assert set(files.figures) == {"history", "residuals", "frames"}
    assert len(files.images) == 5  # one overlay per image
    html = files.html.read_text(encoding="utf-8")
    jpegs = _embedded(html, "jpeg")
    assert not _embedded(html, "png")  # the figures are vector, inline
    for svg in files.figures.values():
        assert html.count(svg) == 1 and svg.startswith("<svg ")  # each figure inline, once
        ET.fromstring(svg)  # well-formed XML
    assert html.count("<svg ") - html.count("<svg x=") == 3  # three figures (nested <svg x=...> clip their axes)
    assert jpegs == list(files.images)  # each overlay embedded once, as JPEG, in image order
    for data in jpegs:
        assert data[:3] == b"\xff\xd8\xff"  # JPEG's start-of-image marker
    overlay = _decode(jpegs[0])
    assert overlay.shape[:2] == (640, 800)  # reduced to 800 pixels wide, the image's aspect ratio kept
    assert np.median(overlay) == pytest.approx(90, abs=3)  # drawn over the image given
    assert np.median(_decode(jpegs[1])) == pytest.approx(238, abs=3)  # without one: the empty grey frame
    x_name, z_name = scene.problem.unknown_names
    for word in (
        x_name,
        z_name,
        "Warnings",
        "Against the known truth",
        "shot-3.png",
        "&plusmn;",
        "Strongest correlations",
        'class="corr"',  # the correlation matrix, as a table
        "plate outline (calibrated chain)",  # the overlays' legend, in the page
    ):
        assert word in html
    assert all(ref.startswith("data:image/jpeg;base64,") for ref in _references(html))
    assert "<script" not in html and "@import" not in html  # nothing fetched from elsewhere, no script


def _photo_like(rng, h: int, w: int) -> np.ndarray:
    """A colour image that compresses like a photograph of a lab: smooth shapes, edges, sensor noise (1.5 levels)."""
    small = rng.integers(0, 255, (h // 32, w // 32, 3)).astype(np.uint8)
    img = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC).astype(float)
    img[h // 4 : 3 * h // 4, w // 3 : 2 * w // 3] = 235.0  # a white sheet
    img += rng.normal(0, 1.5, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_a_15_image_report_stays_under_2_mb_with_photographs(tmp_path):
    """Issue 15's budget: a mailable page of at most 2 MB for 15 images of 1280 x 1024 (the demo camera's size,
    larger than the rct set's 640 x 480), drawn over photo-like images handed over as the detection keeps them."""
    from graphcal.io.previews import make_preview

    scene = make_scene("moving", num_images=15, seed=6)
    result = calibrate(scene.problem)
    rng = np.random.default_rng(0)
    cam = scene.problem.camera
    assert (cam.width, cam.height) == (1280, 1024)
    images = [make_preview(_photo_like(rng, 1024, 1280), 800) for _ in range(15)]
    files = write_report(tmp_path, result, scene.problem, images=images, truth=scene.truth)
    size = files.html.stat().st_size
    assert size <= 2_000_000, f"report.html is {size / 1e6:.2f} MB"
    assert len(_embedded(files.html.read_text(encoding="utf-8"), "jpeg")) == 15


def test_links_are_relative_paths_inside_the_folder(tmp_path):
    from graphcal.errors import InputError

    scene = make_scene("moving", num_images=4, seed=3)
    result = calibrate(scene.problem)
    (tmp_path / "result.json").write_text("{}")
    page = write_report(tmp_path, result, scene.problem, links={"the result": "result.json"}).html
    refs = [r for r in _references(page.read_text(encoding="utf-8")) if not r.startswith("data:")]
    assert refs == ["result.json"]
    for bad in ("../elsewhere/result.json", "/tmp/result.json", "C:/result.json", "sub\\result.json", ""):
        with pytest.raises(InputError, match="links"):
            write_report(tmp_path, result, scene.problem, links={"x": bad})


def test_a_preview_keeps_the_aspect_ratio_and_8_bit_grey_or_colour():
    from graphcal.io.previews import make_preview, preview_width

    grey16 = (np.arange(2000 * 1500, dtype=np.uint16).reshape(1500, 2000) % 4096) * 16
    p = make_preview(grey16, 1000)
    img = p.image()
    assert (p.width, p.height) == (2000, 1500) and img.shape == (750, 1000) and img.dtype == np.uint8
    colour = np.zeros((480, 640, 3), np.uint8)
    colour[..., 2] = 200  # red in OpenCV's BGR
    back = make_preview(colour, 1000).image()
    assert back.shape == (480, 640, 3) and abs(int(back[..., 2].mean()) - 200) <= 2 and back[..., 0].max() < 10
    # The overlays' width: 800 up to 24 images, then shrinking with the square root of the count, never below 400.
    assert preview_width(15) == preview_width(24) == 800
    assert preview_width(96) == 400 and preview_width(54) == 533 and preview_width(1000) == 400


def test_summary_table_has_values_and_sigmas_in_pose_type_zero():
    scene = make_scene("moving", num_images=6, seed=2)
    result = calibrate(scene.problem, start=scene.truth, hold={"base_H_cal": ["tz"]})
    rows = {r["name"]: r for r in pose_table(result)}
    assert list(rows) == ["cam_H_tool", "base_H_cal"]
    assert rows["base_H_cal"]["sigmas"][2] == 0.0  # held
    assert all(s > 0 for s in rows["cam_H_tool"]["sigmas"])
    from graphcal.pose import matrix_to_halcon_pose

    np.testing.assert_allclose(rows["cam_H_tool"]["values"], matrix_to_halcon_pose(result.cam_H_tool, 0)[:6])


def test_dropped_and_outlier_images_are_named_in_plain_words(tmp_path):
    scene = make_scene("moving", num_images=8, seed=5)
    obs = list(scene.problem.observations)
    rng = np.random.default_rng(0)
    obs[3] = Observation(obs[3].points_cal, obs[3].pixels + rng.normal(0, 25, obs[3].pixels.shape))  # a wrong pairing
    problem = HandEyeProblem("moving", scene.problem.camera, obs, scene.problem.base_H_tool)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        result = calibrate(problem, drop_outlier_images=True)
    assert result.dropped_images == (3,)
    names = [f"pic{i}.png" for i in range(8)]
    words = plain_warnings(
        result,
        failures=[(9, "pic9.png", "plate not found")],
        check=[Diagnostic("input-pose-pair", "warning", "Inconsistent pose pair ({image[0]},{image[1]}): ...", (0, 3))],
    )
    text = " ".join(words)
    assert "Dropped images 3" in text
    assert "pic9.png (data-set image 9) was left out: plate not found" in text
    assert "Input-pose check: Inconsistent pose pair" in text
    files = write_report(tmp_path, result, problem, image_names=names)
    assert len(files.images) == 8  # the dropped image is drawn too, marked
    html = files.html.read_text(encoding="utf-8")
    assert "DROPPED" in html and "dropped: does not fit the others" in html


def test_degenerate_motion_is_explained(tmp_path):
    from graphcal.testing import scara_scene

    scene = scara_scene("moving", num_images=8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        result = calibrate(scene.problem)
    words = plain_warnings(result)
    assert any("baseTz" in w for w in words), words
    page = write_report(tmp_path, result, scene.problem).html.read_text(encoding="utf-8")
    assert "(held)" in page  # the held parameter is marked in the page's table


def test_pose_pair_report_has_no_overlays_but_every_figure(tmp_path):
    scene = make_scene("stationary", num_images=6, seed=8, pixel_noise=0.0)
    rng = np.random.default_rng(1)
    import gtsam

    from graphcal.pose import from_pose3, to_pose3

    obs = [
        PoseObservation(from_pose3(to_pose3(c).retract(np.r_[rng.normal(0, 1e-3, 3), rng.normal(0, 5e-4, 3)])))
        for c in scene.cam_H_cal
    ]
    problem = HandEyeProblem("stationary", None, obs, scene.problem.base_H_tool)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        result = calibrate(problem)
    files = write_report(tmp_path, result, problem)
    assert files.images == ()
    for svg in files.figures.values():
        assert ET.fromstring(svg).tag == "{http://www.w3.org/2000/svg}svg"
    html = files.html.read_text(encoding="utf-8")
    assert "<h2>Images</h2>" not in html and "Per-pose-pair table" in html  # no image views; pose rows instead
    assert gtsam  # used through to_pose3


def _pose_pair_problem():
    """A stationary-camera pose-pair problem: measured plate poses 1 mrad / 0.5 mm off the chain, no marks."""
    from graphcal.pose import from_pose3, to_pose3

    scene = make_scene("stationary", num_images=6, seed=8, pixel_noise=0.0)
    rng = np.random.default_rng(1)
    obs = [
        PoseObservation(from_pose3(to_pose3(c).retract(np.r_[rng.normal(0, 1e-3, 3), rng.normal(0, 5e-4, 3)])))
        for c in scene.cam_H_cal
    ]
    return HandEyeProblem("stationary", None, obs, scene.problem.base_H_tool)


def _visible_text(page: str) -> str:
    import html as _html

    text = re.sub(r"<img[^>]*>|<style.*?</style>", " ", page, flags=re.S)
    return " ".join(_html.unescape(re.sub(r"<[^>]+>", " ", text)).split())


def test_pose_pair_report_and_summary_show_pose_residuals_in_mm_and_deg_never_pixels(tmp_path):
    from graphcal.pose import rotation_angle
    from graphcal.report.text import quality_lines

    problem = _pose_pair_problem()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        result = calibrate(problem)
    # The residuals computed here from the poses: rotation angle and translation of inv(measured) @ chain.
    x, z = (result.poses[n] for n in result.unknown_names)
    rot, trans = [], []
    for middle, obs in zip(problem.chain_middles, problem.observations):
        chain = x @ middle @ z
        rel = np.linalg.inv(obs.cam_H_cal) @ chain
        rot.append(np.degrees(rotation_angle(rel[:3, :3], np.eye(3))))
        trans.append(1000 * np.linalg.norm(rel[:3, 3]))
    rms_deg, rms_mm = np.sqrt(np.mean(np.square(rot))), np.sqrt(np.mean(np.square(trans)))

    page = _visible_text(write_report(tmp_path, result, problem).html.read_text(encoding="utf-8"))
    verdict = re.search(r"Converged in .*? used of \d+\.", page).group(0)
    summary = "\n".join(quality_lines(result))
    for text in (verdict, summary):
        assert "nan" not in text.lower() and "px" not in text and "images used" not in text, text
    m = re.search(r"Pose residuals .*?RMS ([\d.]+) mm / ([\d.]+) deg", verdict)
    n = re.search(r"pose residuals +([\d.]+) mm / ([\d.]+) deg RMS", summary)
    assert m and n, (verdict, summary)
    for shown_mm, shown_deg in (m.groups(), n.groups()):
        # 3 significant digits shown; the translation of Log(...) differs from inv(measured) @ chain's by the
        # rotation's first-order term (1 mrad here: 0.1 %): 1 % covers both.
        assert float(shown_deg) == pytest.approx(rms_deg, rel=0.01)
        assert float(shown_mm) == pytest.approx(rms_mm, rel=0.01)
    assert "6 pose pairs used of 6" in verdict
    uncertainty = page[page.index("Uncertainty") :]
    assert "pose observations' noise" in uncertainty and "px" not in uncertainty.split("Strongest")[0]


def test_report_checks_its_arguments(tmp_path):
    scene = make_scene("moving", num_images=4, seed=3)
    result = calibrate(scene.problem)
    from graphcal.errors import InputError

    with pytest.raises(InputError, match="image_names"):
        write_report(tmp_path, result, scene.problem, image_names=["a"])
    with pytest.raises(InputError, match="not an existing folder"):
        write_report(tmp_path / "nope", result, scene.problem)


def test_the_verdict_colour_follows_the_most_serious_diagnostic(tmp_path):
    import re

    def verdict(result, problem, name):
        page = write_report(tmp_path / name, result, problem).html.read_text(encoding="utf-8")
        return re.search(r'class="verdict (\w+)"', page).group(1)

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "c").mkdir()
    # Six images: only the 'few-images' information: still green.
    few = make_scene("moving", num_images=6, pixel_noise=0.2, seed=3)
    result = calibrate(few.problem, pixel_sigma=0.2)
    assert [d.code for d in result.diagnostics] == []
    assert verdict(result, few.problem, "a") == "ok"
    # A declared pixel sigma 4 times too small: the model does not fit it, a warning, amber.
    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        optimistic = calibrate(scene.problem, pixel_sigma=0.05)
    assert "model-misfit" in [d.code for d in optimistic.diagnostics]
    assert verdict(optimistic, scene.problem, "b") == "caution"
    # A gross outlier image (an image that does not belong to its robot pose): an error, red, do not trust it.
    from graphcal.testing import with_image_replaced

    bad = with_image_replaced(scene.problem, 4, 8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        flagged = calibrate(bad, pixel_sigma=0.2)
    (tmp_path / "d").mkdir()
    assert verdict(flagged, bad, "d") == "bad"
    assert "Do not trust this result" in (tmp_path / "d" / "report.html").read_text(encoding="utf-8")
    # Not converged (one iteration is not enough to settle): an error, red.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        stopped = calibrate(scene.problem, max_iterations=1)
    assert not stopped.converged and verdict(stopped, scene.problem, "c") == "bad"


def test_a_forced_model_says_what_it_assumes_not_what_the_data_showed():
    """With model='pixel-noise' forced on data with a per-image error, the terminal lines say the model is forced
    and assumed, name the component the tests found, and do not claim the camera tests found nothing (they did
    not run)."""
    import warnings

    import gtsam

    from graphcal import HandEyeProblem, calibrate
    from graphcal.errors import GraphcalWarning
    from graphcal.report.error_model import error_model_lines
    from graphcal.synthetic import make_scene

    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=3)
    rng = np.random.default_rng(3)
    noisy = np.array(
        [t @ gtsam.Pose3.Expmap(np.r_[rng.normal(0, 0.002, 3), rng.normal(0, 0.003, 3)]).matrix() for t in
         scene.problem.base_H_tool]
    )  # fmt: skip
    problem = HandEyeProblem("moving", scene.problem.camera, scene.problem.observations, noisy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        forced = calibrate(problem, model="pixel-noise")
        chosen = calibrate(problem)
    text = "\n".join(error_model_lines(forced))
    assert "forced" in text and "assumed" in text and "explains the residuals" not in text
    assert "the tests found per-image error that this model leaves out" in text
    assert "the tests found nothing" not in text and "not tested: the model was forced" in text
    auto = "\n".join(error_model_lines(chosen))
    assert chosen.model == "per-image" and "forced" not in auto


def test_calibrate_dataset_draws_the_overlays_from_the_images_the_detection_kept(data_dir, tmp_path, monkeypatch):
    """The detection decodes every image once and keeps a reduced copy; the report does not read the files again."""
    from pathlib import Path

    import graphcal.report.overlays as overlays
    from graphcal.app.calibrate import calibrate_dataset
    from graphcal.datasets import load_dataset

    folder = data_dir / "visp_tutorial_eye_in_hand_2022"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    manifest = Path(__file__).resolve().parent.parent / "examples" / "datasets" / "visp_tutorial_eye_in_hand_2022.yaml"
    dataset = load_dataset(folder, manifest)
    used = dataset.used_images()
    assert len(dataset.previews) == len(dataset.image_names) and all(dataset.previews[i] for i in used)
    first = cv2.imread(str(folder / dataset.image_names[used[0]]), cv2.IMREAD_UNCHANGED)
    kept = dataset.previews[used[0]]
    assert (kept.width, kept.height) == (first.shape[1], first.shape[0])
    small = kept.image()
    shrunk = cv2.resize(first, small.shape[1::-1], interpolation=cv2.INTER_AREA)
    assert np.abs(small.astype(int) - shrunk.astype(int)).mean() < 2.0  # the same picture, JPEG 95's rounding

    def no_second_decoding(path):
        raise AssertionError(f"the report decoded {path} again")

    monkeypatch.setattr(overlays, "read_image", no_second_decoding)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        run = calibrate_dataset(dataset, tmp_path / "out", cross_check=False)
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert page.count('src="data:image/jpeg;base64,') == len(used)
    assert "report.html" in run.files and not any(f.startswith("figures/") for f in run.files)


def test_importing_the_report_package_does_not_import_matplotlib():
    """No module of the report, the detection or the CLI's outputs imports matplotlib (the figures are SVG that
    graphcal writes itself; tests/test_imports.py checks a whole `calibrate` with its report)."""
    import subprocess
    import sys

    code = (
        "import sys, graphcal.report, graphcal.io.previews, graphcal.datasets, graphcal.app.outputs; "
        "print('matplotlib' in sys.modules)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"
