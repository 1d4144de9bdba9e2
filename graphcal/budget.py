"""The error budget: which errors explain a calibration's residuals, how large each is, and the covariance they give.

Real cells have errors that act per image (the robot's absolute accuracy, a plate pose that jitters, timing),
which pixel noise does not describe: they move all marks of an image together. The budget separates them.

* **The detection floor.** Each image fitted alone (its own plate pose ``C_i``, six parameters, iterated to the
  minimum: :meth:`graphcal.engine.chain_batch.ChainBatch.own_fits`) leaves the residual its marks cannot explain:
  pooled over the images, ``s_px^2 = sum_i floor_i / (2N - 6M)`` is the per-mark pixel noise, whatever the chain
  does (N marks, M images).
* **Is there a per-image error?** The chain ties the M image poses to 12 parameters. Under pixel noise alone the
  chain's extra residual ``chain - floor`` (6M - 12 degrees of freedom) and the floor (2N - 6M) are independent
  chi-square sums of the same variance, so ``F = [(chain - floor) / (6M - 12)] / [floor / (2N - 6M)]`` has the
  F(6M - 12, 2N - 6M) distribution (nested linear models). The component is present when ``F`` exceeds its
  ``1 - PER_IMAGE_ALPHA`` quantile: a false alarm rate of ``PER_IMAGE_ALPHA`` on data with pixel noise only
  (measured in bench/honesty.py).
* **How large?** The per-image error is modelled as an error of the robot pose: a right perturbation ``eps_i ~ N(0,
  diag(s_rot^2 I3, s_trans^2 I3))`` of ``base_H_tool_i`` in the tool frame, which moves ``C_i`` by ``M_i eps_i``
  (:meth:`graphcal.problem.RobotChain.robot_tangent_map`). Each image's pose discrepancy ``d_i`` (the step its own
  fit would take from the chain, camera frame) then has the covariance ``V_i = s_px^2 N_i^-1 + M_i D M_i^T``. The
  ratio ``s_rot : s_trans`` comes from restricted maximum likelihood (REML, :mod:`graphcal.reml`) on the ``d_i``
  with the 12 chain parameters as fixed effects; the overall size from the pixel-space moment ``E[sum_i u_i^T N_i
  u_i] = s_px^2 (6M - n) + tr(N (I - P) Q(D))`` (``u`` the discrepancies the chain fit leaves, ``P`` its projector):
  the size that explains the residuals the marks show. (REML alone follows the directions the pixels see least as
  much as the others, and on real cells, where the errors are systematic rather than independent, it overstated the
  spread of the estimate two- to tenfold; the moment fixes the size in the metric the estimate and a new image's
  marks are measured in.)
* **The covariance** of the estimate (the exact-robot estimator, or with refined intrinsics) under that model is
  the sandwich ``H^-1 (s_px^2 H_marks + H_other + S) H^-1`` with ``S = sum_i L_i^T D L_i``, ``L_i = M_i^T
  J_C,i^T J_theta,i``: each component with its own scale, none from a single variance factor. Images that
  repeat a robot pose share one draw of its error (``S`` sums over poses, ``L`` over the images of each): they
  are not independent information (:mod:`graphcal.repeats`; copies of one image, which carry none, are used once).
* **Intrinsics.** Are the camera's parameters part of the error? Two tests, each at ``INTRINSICS_ALPHA / 2``
  (so the false alarm rate is at most ``INTRINSICS_ALPHA``); the camera is refined when either rejects it.

  - *The camera against the images alone* (:func:`camera_fit_test`). With every image keeping its own plate pose,
    refining the camera's k parameters lowers the images' own fits' residual by ``Delta = g^T H^-1 g`` (the
    camera's normal equations summed over the images, each with its plate pose eliminated). Under pixel noise that is an
    F(k, 2N - 6M - k) ratio against the rest of the floor, whatever the robot poses do: nested linear models
    again. It sees distortion and principal point errors; a focal length error hides in each image's depth.
  - *The camera against the chain* (:func:`intrinsics_test`, a score or Lagrange multiplier test at the fit that
    holds the camera, where the hypothesis "it is right" holds, so no refinement needs to converge first). The
    objective's gradient with respect to the camera's parameters, with the poses profiled out,
    ``s = g_K - H_KP H_PP^-1 g_P``, has the covariance ``A meat A^T`` (``A = [-H_KP H_PP^-1, I]``, the meat of the
    sandwich below, with the per-image error) when the camera is right, and ``s^T (A meat A^T)^-1 s`` is then
    chi-square(k). It sees what the robot motion reveals, a focal length error among it.

  Both are stricter than the per-image test: the per-image error in the meat is itself an estimate from few
  images, and a camera refined without need costs accuracy (the principal point trades against the camera's
  rotation).

Units: variances in the solve's whitened units inside (the residuals divided by the solve's pixel sigma);
:class:`ErrorBudget` reports pixels, degrees and millimetres.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import gtsam
import numpy as np

from graphcal import _linalg
from graphcal._distributions import chi2_isf, chi2_ppf, chi2_sf, f_sf
from graphcal._readonly import ReadOnlyDict
from graphcal.reml import reml_variances, weighted_fit
from graphcal.sandwich import (  # noqa: F401  (the budget's sandwich, importable from here as before)
    SandwichParts,
    budget_covariance,
    covariance_of_sandwich,
    marks_gram,
    sandwich,
    sandwich_of_normals,
    sandwich_parts,
)
from graphcal.transforms import log_se3

__all__ = [
    "PER_IMAGE_ALPHA",
    "INTRINSICS_ALPHA",
    "ComponentTest",
    "ErrorBudget",
    "ImageSystems",
    "image_systems",
    "per_image_test",
    "discrepancy_statistics",
    "is_outlier",
    "outlier_excess",
    "GROSS_SCREEN_FACTOR",
    "estimate_per_image",
    "selectors",
    "budget_covariance",
    "intrinsics_test",
    "camera_fit_test",
    "sandwich",
    "sandwich_of_normals",
    "SandwichParts",
    "sandwich_parts",
    "marks_gram",
    "covariance_of_sandwich",
    "NOISE_FREE",
]

#: False alarm rate of the per-image error test on data with pixel noise only.
PER_IMAGE_ALPHA = 0.01
#: False alarm rate of the two intrinsics tests together (given the per-image error).
INTRINSICS_ALPHA = 0.001
# The images' own fits from the gross-mark screen's fits stop at a step below this (rad and length unit;
# ChainBatch.own_fits; from the chain they stop below its default, 1e-12).
_OWN_FIT_STEP_FROM_SCREEN = 1e-11
#: A floor variance (whitened, squared pixels at 1 px) below this is noise-free data (synthetic): no test applies.
NOISE_FREE = 1e-14
# An image whose pose discrepancy is this improbable under the budget is screened out of the estimate of it.
_SCREEN_ALPHA = 1e-4
#: A screened image whose statistic exceeds the screening threshold this many times is a gross error (an image that
#: does not belong to its robot pose: severity error). Measured: the real sets' images screened under forced models
#: reach 2.4 times it, a copied, swapped or mirrored image 1e8 times and more (docs/quality.md).
GROSS_SCREEN_FACTOR = 10.0
#: A per-image error beyond either of these (rad, m) is more than a robot's absolute accuracy leaves (an industrial
#: arm 0.1-1 mm, a cobot a few mm): the messages name images and robot poses that do not belong together first.
MISMATCH_PER_IMAGE = (math.radians(1.0), 5e-3)


def _json_number(value: float) -> float | None:
    """A float for JSON: None when it is not finite (a test that did not apply)."""
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class ComponentTest:
    """The statistical test that decided whether an error component is present.

    Attributes
    ----------
    component : {'per_image', 'intrinsics'}
    statistic : float
        The F ratio (per-image) or the score statistic (intrinsics).
    dof : tuple of float
        Its degrees of freedom: (6M - n, 2N - 6M) for the F test, (k,) for the score test.
    p_value : float
        The probability of a statistic this large without the component.
    alpha : float
        The test's level: the component is present when ``p_value < alpha``.
    present : bool
    method : str
        What was compared, in words.
    label : str
        A short name: ``'per-image'``, ``'camera alone'`` (against the images' own fits), ``'camera in chain'``
        (the score test), ``'per-image, refined camera'``.
    left_out : tuple of int
        The problem's images the test left out (screened as gross errors).
    """

    component: str
    statistic: float
    dof: tuple
    p_value: float
    alpha: float
    present: bool
    method: str
    label: str = ""
    left_out: tuple = ()

    def as_dict(self) -> dict:
        """JSON values."""
        return {
            "component": self.component,
            "statistic": _json_number(self.statistic),
            "dof": [float(v) for v in self.dof],
            "p_value": _json_number(self.p_value),
            "alpha": float(self.alpha),
            "present": bool(self.present),
            "method": self.method,
            "label": self.label,
            "left_out": [int(i) for i in self.left_out],
        }


@dataclass(frozen=True)
class ErrorBudget:
    """What explains a calibration's residuals.

    Attributes
    ----------
    pixel_sigma : float
        Per-mark noise, pixels per coordinate: the detection floor (the images' own pose fits), or the declared
        ``pixel_sigma``.
    floor_sigma : float
        The detection floor, pixels per coordinate (what ``pixel_sigma`` is unless one was declared).
    floor_rms : float
        RMS residual of the images' own pose fits, pixels (the floor, as a reprojection RMS).
    chain_rms : float
        RMS residual of the chain, pixels (as the reprojection RMS; robust weights applied).
    per_image_rotation : float
        Standard deviation per axis of the per-image error as a robot-pose rotation (tool frame), radians; 0 when
        the component is absent.
    per_image_translation : float
        The same for the translation, metres.
    intrinsics : mapping of str to float
        The refined camera parameters' standard deviations (their units); empty when the camera is fixed.
    shares : mapping of str to float
        Fraction of the chain's squared residuals each component explains: ``'pixels'``, ``'per_image'``,
        ``'intrinsics'`` (the decrease the refinement brought, against the fixed camera's residuals).
    covariance_shares : mapping of str to float
        Fraction of the calibrated poses' covariance each component makes (``tr(C^-1 C_c) / n``, unit-free):
        what limits the calibration's accuracy. ``'intrinsics'`` is what not knowing the camera adds.
    tests : tuple of ComponentTest
    screened : tuple of int
        The problem's images left out of the per-image estimate because their discrepancy was far outside the
        budget (flagged by a diagnostic, still in the fit).
    screened_excess : tuple of float
        Per screened image (same order), its statistic over the screening's threshold (:func:`outlier_excess`):
        from ``GROSS_SCREEN_FACTOR`` on, a gross error.
    dominant : str
        The component with the largest covariance share: ``'pixels'``, ``'per_image'`` (for the errors-in-variables
        model: the robot noise) or ``'intrinsics'``.
    requested : str
        The model asked for: ``'auto'``, or the one forced.
    new_image_rms : float
        What the calibration predicts for the marks of a new image like these (robot pose, distance), RMS
        pixels: its pixel noise, its per-image error and the calibration's own uncertainty.
    base_point_error : float
        The 1-sigma RMS 3-D error (length unit) of a point on the optical axis at the plate's distance, mapped
        from the camera into the robot base (moving camera: through a new robot pose, whose per-image error is
        included).
    plate_distance : float
        That distance: the median distance of the plate's centre from the camera (length unit).
    """

    pixel_sigma: float
    floor_sigma: float
    floor_rms: float
    chain_rms: float = math.nan
    per_image_rotation: float = 0.0
    per_image_translation: float = 0.0
    intrinsics: dict = field(default_factory=dict)
    shares: dict = field(default_factory=dict)
    covariance_shares: dict = field(default_factory=dict)
    tests: tuple = ()
    screened: tuple = ()
    screened_excess: tuple = ()
    dominant: str = "pixels"
    requested: str = "auto"
    new_image_rms: float = math.nan
    base_point_error: float = math.nan
    plate_distance: float = math.nan

    def __post_init__(self) -> None:
        object.__setattr__(self, "intrinsics", ReadOnlyDict(self.intrinsics))
        object.__setattr__(self, "shares", ReadOnlyDict(self.shares))
        object.__setattr__(self, "covariance_shares", ReadOnlyDict(self.covariance_shares))
        object.__setattr__(self, "tests", tuple(self.tests))
        object.__setattr__(self, "screened", tuple(int(i) for i in self.screened))
        object.__setattr__(self, "screened_excess", tuple(float(v) for v in self.screened_excess))

    @property
    def has_per_image(self) -> bool:
        """True when a per-image error is part of the budget."""
        return self.per_image_rotation > 0 or self.per_image_translation > 0

    @property
    def summary(self) -> str:
        """What dominates, in one sentence."""
        px = f"{self.pixel_sigma:.3g} px"
        per_image = (
            f"a per-image error of about {1000 * self.per_image_translation:.2g} mm / "
            f"{math.degrees(self.per_image_rotation):.2g} deg (as a robot-pose error)"
        )
        if self.dominant == "per_image":
            return (
                f"{per_image[0].upper()}{per_image[1:]} dominates the pixel noise ({px} per coordinate; each image's "
                f"own fit leaves {self.floor_rms:.3g} px RMS, the chain {self.chain_rms:.3g} px): "
                + (
                    "more than a robot's absolute accuracy leaves: images and robot poses that do not belong together "
                    "(a pose paired with another image, taken at another moment, a plate that moved), or the poses' "
                    "units or convention."
                    if self.per_image_rotation > MISMATCH_PER_IMAGE[0]
                    or self.per_image_translation > MISMATCH_PER_IMAGE[1]
                    else "likely the robot's absolute accuracy, or images and robot poses that do not quite belong "
                    "together (timing, a plate that moved)."
                )
            )
        if self.dominant == "intrinsics":
            removed = self.shares.get("intrinsics")
            why = (
                f"they were off (refining them removed {100 * removed:.0f} % of the residuals) and " if removed else ""
            )
            return (
                f"The camera's parameters dominate: {why}the hand-eye images determine them less well than the "
                f"poses (pixel noise {px})."
            )
        also = []
        if self.has_per_image:
            also.append(per_image)
        if self.intrinsics:
            also.append("the uncertainty of the refined camera parameters")
        if also:
            return f"Pixel noise ({px} per coordinate) limits the calibration more than " + " and ".join(also) + "."
        found = [t for t in self.tests if t.component == "per_image" and t.present]
        if self.requested != "auto" and found:
            return (
                f"Pixel noise ({px} per coordinate) alone, as the forced model assumes; the residuals show an error "
                f"that acts per image (each image's own fit leaves {self.floor_rms:.3g} px RMS, the chain "
                f"{self.chain_rms:.3g} px), which the sigmas leave out."
            )
        return f"Pixel noise ({px} per coordinate) explains the residuals: no error acts per image."

    def as_dict(self) -> dict:
        """JSON values: pixels, degrees and millimetres as the keys say."""
        return {
            "pixel_sigma_px": float(self.pixel_sigma),
            "floor_sigma_px": float(self.floor_sigma),
            "floor_rms_px": float(self.floor_rms),
            "chain_rms_px": _json_number(self.chain_rms),
            "requested": self.requested,
            "per_image_rotation_deg": math.degrees(self.per_image_rotation),
            "per_image_translation_mm": 1000.0 * self.per_image_translation,
            "intrinsics_sigmas": {k: float(v) for k, v in self.intrinsics.items()},
            "shares": {k: float(v) for k, v in self.shares.items()},
            "covariance_shares": {k: float(v) for k, v in self.covariance_shares.items()},
            "tests": [t.as_dict() for t in self.tests],
            "screened_images": list(self.screened),
            "screened_excess": [_json_number(v) for v in self.screened_excess],
            "dominant": self.dominant,
            "summary": self.summary,
            "new_image_rms_px": _json_number(self.new_image_rms),
            "base_point_error_mm": _json_number(1000.0 * self.base_point_error),
            "plate_distance_mm": _json_number(1000.0 * self.plate_distance),
        }


@dataclass(frozen=True)
class ImageSystems:
    """Each image's part of a chain fit, linearised at the solution (whitened by the solve's pixel sigma).

    Attributes
    ----------
    chain_sq : (M,) float
        Each image's squared residual under the chain.
    floor_sq : (M,) float
        What remains when the image's own plate pose is fitted (its pose fit's floor).
    counts : (M,) int
        Marks per image.
    d : (M, 6) float
        The step each image's own fit would take from the chain: camera-frame perturbation of ``C_i``
        ([rot (rad), trans (length unit)]).
    N : (M, 6, 6) float
        The image's information about ``C_i`` (same frame).
    T : (M, 6, n) float
        The derivative of ``C_i`` (camera frame) with respect to the free pose variables (X first).
    robot_map : (M, 6, 6) float
        The derivative of ``C_i`` (camera frame) with respect to a right perturbation of the robot pose (tool
        frame, [rot, trans]).
    own : (M, 4, 4) float
        The images' own plate pose fits ``cam_H_cal`` (``Exp(d_i) C_i``).
    own_batch : graphcal.engine.chain_batch.ChainBatch or None
        The plain batch the own fits ran on, when its last evaluation is their last linearisation with its rows
        kept (``own_batch.last_rows``: the poses their last step started from, below 1e-11 from the screen's
        poses, 1e-12 else, and the rows there); the camera-alone test's Gram matrix reads them
        (:func:`graphcal.model_choice.intrinsics_tests`). None otherwise (not converged, images in several blocks,
        merged or subset systems).
    """

    chain_sq: np.ndarray
    floor_sq: np.ndarray
    counts: np.ndarray
    d: np.ndarray
    N: np.ndarray
    T: np.ndarray
    robot_map: np.ndarray
    own: np.ndarray
    own_batch: object = field(default=None, repr=False, compare=False)

    @functools.cached_property
    def full_rank(self) -> bool:
        """Whether every image's marks determine all six parameters of its plate pose (not so for a telecentric
        camera, which cannot see depth). (Computed once per systems object: a calibration asks four times.)"""
        # Where N_i less 1e-12 tr(N_i) I is positive definite, its smallest eigenvalue is above 1e-12 tr(N_i) >=
        # 1e-12 times its largest: full rank, without the eigenvalues (a Cholesky factor costs less); else they
        # decide.
        if not np.all(np.isfinite(self.N)):  # (a Cholesky factor of NaNs does not fail)
            return False
        trace = np.einsum("mii->m", self.N)
        try:
            _linalg.cholesky(self.N - (1e-12 * trace)[:, None, None] * np.eye(6))
            return True
        except np.linalg.LinAlgError:
            pass
        eig = np.linalg.eigvalsh(self.N)
        return bool(np.all(eig[:, 0] > 1e-12 * np.maximum(eig[:, -1], 1e-300)))

    @property
    def floor_variance(self) -> float:
        """The pooled floor variance per mark coordinate (whitened units)."""
        dof = 2 * int(self.counts.sum()) - 6 * len(self.counts)
        return float(self.floor_sq.sum()) / max(dof, 1)

    def merged(self, labels: np.ndarray) -> ImageSystems:
        """The systems with the images of each label merged into one (images that repeat a robot pose: one plate
        pose, one draw of its error), in order of the labels (0, 1, ...).

        Linearised: the merged image's own fit is the information-weighted mean of its images' own fits, and its
        floor adds their scatter about that mean (what fitting one plate pose to all their marks leaves).
        """
        labels = np.asarray(labels, dtype=int)
        out = {k: [] for k in ("chain_sq", "floor_sq", "counts", "d", "N", "T", "robot_map", "own")}
        for g in range(int(labels.max()) + 1):
            idx = np.flatnonzero(labels == g)
            n_sum = self.N[idx].sum(axis=0)
            n_inv = np.linalg.pinv(n_sum, hermitian=True)
            d = n_inv @ np.einsum("mij,mj->i", self.N[idx], self.d[idx])
            spread = self.d[idx] - d
            out["floor_sq"].append(self.floor_sq[idx].sum() + np.einsum("mi,mij,mj->", spread, self.N[idx], spread))
            out["chain_sq"].append(self.chain_sq[idx].sum())
            out["counts"].append(self.counts[idx].sum())
            out["d"].append(d)
            out["N"].append(n_sum)
            out["T"].append(n_inv @ np.einsum("mij,mjk->ik", self.N[idx], self.T[idx]))
            out["robot_map"].append(self.robot_map[idx[0]])
            first = idx[0]  # own = Exp(d) C with the first image's chain pose C
            chain_pose = gtsam.Pose3.Expmap(-self.d[first]).matrix() @ self.own[first]
            out["own"].append(gtsam.Pose3.Expmap(d).matrix() @ chain_pose)
        return ImageSystems(**{k: np.array(v) for k, v in out.items()})

    def subset(self, keep) -> ImageSystems:
        """The systems of the images ``keep`` (a boolean mask or indices)."""
        return ImageSystems(*(np.asarray(a)[keep] for a in (self.chain_sq, self.floor_sq, self.counts, self.d,
                                                              self.N, self.T, self.robot_map, self.own)))  # fmt: skip


def image_systems(batch, chain, x_value, z_value, starts: np.ndarray | None = None) -> ImageSystems:
    """The per-image decomposition of a plain chain batch evaluated (with Jacobians) at the solution.

    Parameters
    ----------
    batch : graphcal.engine.chain_batch.ChainBatch
        The marks of the images with marks, evaluated at the solution with Jacobians; its own fits are run on
        it afterwards (a batch of its own: its cache is invalidated).
    chain : graphcal.problem.RobotChain
        Their robot poses (for the per-image error's map).
    x_value, z_value
        The unknowns' values at the solution.
    starts : (M, 4, 4) float, optional
        Where the own fits start (NaN rows: at the chain): the gross-mark screen's fits (``MarkScreen.poses``).

    The images' own fits are iterated to their minimum (:meth:`~graphcal.engine.chain_batch.ChainBatch.own_fits`),
    not taken from one linear step at the chain: an image far off the chain (a wrong robot pose) would otherwise
    show a floor that is the linearisation's error, not its marks' noise.
    """
    upper = batch.a_left[:, :6, :]
    n_images = batch.num_images
    info = np.einsum("mki,mkj->mij", upper, upper)
    cols = []
    # (The batch's adjoints at the solution, Ad(X) and Ad(C_i), where it evaluated the Jacobians; a free Pose3's
    # tangent Jacobian is the identity: no product with it.)
    if batch.jx is not None:
        jx = batch.ad_x if batch.x.kind == "pose3" else batch.ad_x @ batch.jx
        cols.append(np.broadcast_to(jx, (n_images, 6, jx.shape[1])))
    if batch.jz is not None:
        cols.append(batch.ad_c if batch.z.kind == "pose3" else batch.ad_c @ batch.jz)
    tangent = np.concatenate(cols, axis=2) if cols else np.zeros((n_images, 6, 0))
    # The chain's plate poses: those the batch's kept rows were evaluated at (its last evaluation, at the solution:
    # the same products), else formed again. (The own fits' evaluations keep poses of their own.)
    c = batch.last_rows[0] if batch.last_rows is not None else batch.chain_matrices(x_value, z_value).copy()
    robot_map = _robot_map(batch, chain, z_value)
    chain_sq = np.array(batch.sq_norms, dtype=float)
    # (From the screen's fits, at or next to their minimum, a looser step bound: one evaluation fewer, the fits
    # within about 3e-12 of their minimum. From the chain, where the floor may weight a later solve, as before.)
    bound = _OWN_FIT_STEP_FROM_SCREEN if starts is not None else None
    own, floor_sq = batch.own_fits(x_value, z_value, start=starts, step_bound=bound)
    # The step from the chain to the own fit, camera frame: own = Exp(d) C.
    d = log_se3(own @ _linalg.inv(c))
    return ImageSystems(
        chain_sq=chain_sq,
        floor_sq=floor_sq,
        counts=np.array(batch.counts),
        d=d,
        N=info,
        T=np.ascontiguousarray(tangent),
        robot_map=robot_map,
        own=own,
        own_batch=batch if batch.last_rows is not None else None,  # (kept only where they converged)
    )


def _robot_map(batch, chain, z_value) -> np.ndarray:
    """(M, 6, 6) ``d xi_C / d eps`` in the camera frame: how each image's plate pose ``C_i = X A_i Z`` (left
    perturbation) moves when its robot pose ``T_i`` moves to ``T_i Exp(eps)`` (tool frame), at the batch's
    solution. Moving camera, ``A_i = inv(T_i)``: ``Ad(C_i) (-Ad(inv(Z) T_i)) = -Ad(X)`` for every image (one
    adjoint instead of M products; the same map to rounding, 1e-16 relative); otherwise (a stationary camera, or
    middles that are not the chain's) ``Ad(C_i)`` times :meth:`graphcal.problem.RobotChain.robot_tangent_map`."""
    m = batch.num_images
    if (
        chain.moving
        and np.array_equal(batch.rot_a, chain.middles[:, :3, :3])
        and np.array_equal(batch.trans_a, chain.middles[:, :3, 3])
    ):
        out = np.empty((m, 6, 6))
        np.negative(batch.ad_x, out=out)
        return out
    return batch.ad_c @ chain.robot_tangent_map(batch.z.matrix(z_value), chain.base_H_tool)


def per_image_test(systems: ImageSystems, alpha: float = PER_IMAGE_ALPHA, extra: int = 0) -> ComponentTest:
    """The F test of the chain's residuals against the images' own fits (module docstring); ``extra``: parameters
    the chain fitted besides the poses (refined camera parameters), which the images' own fits held."""
    return _per_image_test(systems, alpha, extra, "per-image")


def _per_image_test(systems: ImageSystems, alpha: float, extra: int, label: str = "") -> ComponentTest:
    m = len(systems.counts)
    n = systems.T.shape[2] + extra
    dof_excess = 6 * m - n
    dof_floor = 2 * int(systems.counts.sum()) - 6 * m
    floor = float(systems.floor_sq.sum())
    excess = max(float(systems.chain_sq.sum()) - floor, 0.0)
    if dof_excess <= 0 or dof_floor <= 0:
        return ComponentTest("per_image", math.nan, (dof_excess, dof_floor), math.nan, alpha, False,
                             "too few images or marks to compare the chain with the images' own fits",
                             label)  # fmt: skip
    if not systems.full_rank:
        return ComponentTest("per_image", math.nan, (dof_excess, dof_floor), math.nan, alpha, False,
                             "not applicable: the images' own fits cannot determine their plate poses (a telecentric "
                             "camera does not see depth)", label)  # fmt: skip
    if floor / dof_floor <= NOISE_FREE:
        return ComponentTest("per_image", math.nan, (dof_excess, dof_floor), math.nan, alpha, False,
                             "noise-free marks: the images' own fits leave nothing to compare with", label)  # fmt: skip
    f = (excess / dof_excess) / (floor / dof_floor)
    p = float(f_sf(f, dof_excess, dof_floor))
    return ComponentTest(
        "per_image",
        f,
        (dof_excess, dof_floor),
        p,
        alpha,
        p < alpha,
        "F test: the chain's extra residual per degree of freedom over the images' own pose fits' (the floor)",
        label,
    )


def selectors(systems: ImageSystems) -> list[np.ndarray]:
    """Per image, the covariance of ``C_i`` (camera frame) from a unit variance of the rotation or translation part
    of the robot-pose error: (2, M, 6, 6)."""
    m = systems.robot_map
    out = []
    for part in (slice(0, 3), slice(3, 6)):
        out.append(np.einsum("mik,mjk->mij", m[:, :, part], m[:, :, part]))
    return out


def _fit(systems: ImageSystems, weights: np.ndarray):
    """The weighted fit of the discrepancies on the chain's parameters: (its inverse normal matrix, the residuals)."""
    return weighted_fit(systems.T, systems.d, weights)


def _reml_shape(systems: ImageSystems, pixel_var: float, q: list[np.ndarray]) -> np.ndarray:
    """REML estimates of the rotation and translation variances of the robot-pose error (:mod:`graphcal.reml`)."""
    return reml_variances(systems.T, systems.d, pixel_var * np.linalg.inv(systems.N), q)


def estimate_per_image(systems: ImageSystems, pixel_var: float) -> tuple[float, float]:
    """The robot-pose error's rotation and translation variances that explain the discrepancies (rad^2, unit^2).

    The ratio from REML, the size from the pixel-metric moment of the residual discrepancies (module docstring).

    Parameters
    ----------
    systems : ImageSystems
    pixel_var : float
        The per-mark variance (whitened units): the floor, or the declared sigma's (1).
    """
    q = selectors(systems)
    shape = _reml_shape(systems, pixel_var, q)
    inverse, u = _fit(systems, systems.N)
    observed = float(np.einsum("mi,mij,mj->", u, systems.N, u))

    def expected(v: np.ndarray) -> float:
        return _expected_quadratic(systems, inverse, v)

    noise = expected(pixel_var * np.linalg.inv(systems.N))
    parts = [expected(shape[0] * q[0]), expected(shape[1] * q[1])]
    unit = parts[0] + parts[1]
    scale = max(observed - noise, 0.0) / unit if unit > 0 else 0.0
    # A component REML holds at its bound (or that its fixed point crept towards it) explains no share of the
    # discrepancies: it is absent, zero, not the bound's 1e-24 times the size (which would read as "5e-11 deg").
    rot, trans = (0.0 if part <= _ABSENT_SHARE * unit else float(v) for v, part in zip(shape, parts))
    return float(rot * scale), float(trans * scale)


#: A per-image error component whose expected share of the discrepancies is below this is absent (zero).
_ABSENT_SHARE = 1e-12


def _expected_quadratic(systems: ImageSystems, inverse: np.ndarray, v: np.ndarray) -> float:
    """E[u' N u] of the fit's residual discrepancies ``u`` when the discrepancies have covariance ``v`` (M, 6, 6):
    tr(N (I - P) V) over the stacked images, P = T (T' N T)^-1 T' N: per image tr(N_i V_i) minus the projector's
    share, tr(inverse sum_i T_i' N_i V_i N_i T_i); ``inverse`` the fit's inverse normal matrix."""
    nv = np.einsum("mij,mjk->mik", systems.N, v)
    projected = np.einsum("mki,mkl,mlj->ij", systems.T, np.einsum("mij,mjk->mik", nv, systems.N), systems.T)
    return float(np.einsum("mii->", nv)) - float(np.trace(inverse @ projected))


def discrepancy_statistics(
    systems: ImageSystems, pixel_var: float, rot_var: float, trans_var: float, keep: np.ndarray | None = None
) -> np.ndarray:
    """(M,) each image's discrepancy against its covariance under the budget, with the chain refitted to the
    images ``keep`` (a boolean mask; default all): ``r_i^T Cov(r_i)^+ r_i``, chi-square(6) for an image the budget
    describes.

    The chain's linearised refit to the kept images (the pixel-metric fit, as the estimator) moves it by
    ``delta = G sum_keep T_j^T N_j d_j``, ``G = (sum_keep T_j^T N_j T_j)^-1``, and leaves ``r_i = d_i - T_i
    delta``. A kept image's residual has the covariance ``V_i - V_i N_i T_i G T_i^T - T_i G T_i^T N_i V_i + T_i G S
    G T_i^T`` (``S = sum_keep T_j^T N_j V_j N_j T_j``): the estimate's error, which the pixels put where they see
    least, moves it too. An image left out is predicted: ``V_i + T_i G S G T_i^T``. So a gross error is judged
    by a chain it did not pull.
    """
    keep = np.ones(len(systems.counts), dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    q = selectors(systems)
    v = pixel_var * np.linalg.pinv(systems.N, hermitian=True) + rot_var * q[0] + trans_var * q[1]
    t, n = systems.T, systems.N
    g = np.linalg.pinv(np.einsum("mki,mkl,mlj->ij", t[keep], n[keep], t[keep]), rcond=1e-12, hermitian=True)
    nt = np.einsum("mij,mjk->mik", n, t)  # N_i T_i (M, 6, n)
    delta = g @ np.einsum("mki,mk->i", nt[keep], systems.d[keep])
    r = systems.d - np.einsum("mki,i->mk", t, delta)
    middle = np.einsum("mki,mkl,mlj->ij", nt[keep], v[keep], nt[keep])
    tg = np.einsum("mij,jk->mik", t, g)  # T_i G
    spread = np.einsum("mik,kl,mjl->mij", tg, middle, tg)
    cross = np.einsum("mik,mjk->mij", np.einsum("mij,mjk->mik", v, nt), tg)  # V_i N_i T_i G T_i^T
    fitted = v - cross - np.transpose(cross, (0, 2, 1)) + spread
    cov = np.where(keep[:, None, None], fitted, v + spread)
    inv = np.linalg.pinv(0.5 * (cov + np.transpose(cov, (0, 2, 1))), rcond=1e-10, hermitian=True)
    return np.einsum("mi,mij,mj->m", r, inv, r)


def is_outlier(statistic: float, typical: np.ndarray) -> bool:
    """Whether an image's :func:`discrepancy_statistics` value is beyond the ``1 - _SCREEN_ALPHA`` quantile of
    chi-square(6), scaled by the typical image's (``typical``: the others' statistics). Where the model describes
    the typical image only roughly (real cells), every statistic is larger than chi-square(6): an outlier is an
    image far beyond the typical one."""
    inflation = max(1.0, float(np.median(typical)) / float(chi2_ppf(0.5, 6)))
    return bool(statistic > inflation * float(chi2_isf(_SCREEN_ALPHA, 6)))


def outlier_excess(statistic: float, typical: np.ndarray) -> float:
    """An image's :func:`discrepancy_statistics` value over the threshold :func:`is_outlier` judges it by (above 1:
    an outlier; from ``GROSS_SCREEN_FACTOR`` on: a gross error)."""
    inflation = max(1.0, float(np.median(typical)) / float(chi2_ppf(0.5, 6)))
    return float(statistic) / (inflation * float(chi2_isf(_SCREEN_ALPHA, 6)))


def intrinsics_test(gradient: np.ndarray, h: np.ndarray, meat: np.ndarray, k: int,
                    alpha: float = INTRINSICS_ALPHA / 2,
                    pose_inverse: np.ndarray | None = None) -> ComponentTest:  # fmt: skip
    """The score test of the camera's last ``k`` parameters at the fit that holds them (module docstring).

    Parameters
    ----------
    gradient : (n + k,) float
        The objective's gradient at the fit with the camera held (zero in the first n entries, up to the
        solver's tolerance).
    h, meat : (n + k, n + k) float
        :func:`sandwich` at that fit, over the poses' variables and the camera's.
    pose_inverse : (n, n) float, optional
        ``H_PP^-1`` when the caller has it (the fit's own bread inverse: the same matrix to rounding).
    """
    n = len(gradient) - k
    # The camera's score with the poses profiled out, s = g_K - H_KP H_PP^-1 g_P, and its covariance A meat A^T.
    pose_inverse = _linalg.inv(h[:n, :n]) if pose_inverse is None else pose_inverse
    a = np.zeros((k, n + k))
    a[:, :n] = -h[n:, :n] @ pose_inverse
    a[:, n:].flat[:: k + 1] = 1.0  # [-H_KP H_PP^-1, I]
    score = a @ gradient
    statistic = float(score @ _linalg.solve(a @ meat @ a.T, score))
    p = float(chi2_sf(statistic, k))
    return ComponentTest(
        "intrinsics",
        statistic,
        (k,),
        p,
        alpha,
        p < alpha,
        "score test: the pull of the marks on the camera's parameters at the fixed camera, against its covariance "
        "under the per-image budget",
        "camera in chain",
    )


def camera_fit_test(h_kk: np.ndarray, g_k: np.ndarray, floor_sq: np.ndarray, counts: np.ndarray,
                    alpha: float = INTRINSICS_ALPHA / 2) -> ComponentTest:  # fmt: skip
    """The F test of the camera against the images alone: does refining its k parameters, each image keeping its
    own plate pose, lower the images' own fits' residuals more than noise would? (Module docstring.)

    Parameters
    ----------
    h_kk : (M, k, k) float
        Per image, the camera parameters' normal matrix at its own fit with its plate pose eliminated (one image
        of a plane does not determine the camera: singular, the images' sum is not).
    g_k : (M, k) float
        Their right-hand sides.
    floor_sq : (M,) float
        Each image's own fit's squared residual with the camera fixed.
    counts : (M,) int
        Marks per image.
    """
    k = h_kk.shape[2]
    h = h_kk.sum(axis=0)
    g = g_k.sum(axis=0)
    decrease = float(g @ _linalg.lstsq(h, g))
    floor = float(floor_sq.sum())
    dof = 2 * int(counts.sum()) - 6 * len(counts) - k
    if dof <= 0 or floor - decrease <= 0 or floor / max(dof, 1) <= NOISE_FREE:
        return ComponentTest("intrinsics", math.nan, (k, dof), math.nan, alpha, False,
                             "camera fit: too few marks, or noise-free marks", "camera alone")  # fmt: skip
    f = (decrease / k) / ((floor - decrease) / dof)
    p = float(f_sf(f, k, dof))
    return ComponentTest(
        "intrinsics",
        f,
        (k, dof),
        p,
        alpha,
        p < alpha,
        "F test: the images' own pose fits with the camera refined against those with the camera as given",
        "camera alone",
    )
