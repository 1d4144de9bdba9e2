"""A time-stamped pose stream and its interpolation on SE(3).

A stream is a sequence of poses ``a_H_b(t_k)`` (4x4, metres) at strictly increasing time stamps ``t_k`` (seconds,
on the stream's own clock). Between two samples the pose is interpolated along the geodesic of SE(3):

    H(t) = H_k Exp(s xi_k),   xi_k = Log(inv(H_k) H_{k+1}),   s = (t - t_k) / (t_{k+1} - t_k)

(gtsam Pose3 tangent order: [rotation (rad), translation (m)], body frame), corrected for the curve's bend:

    H(t) = H_k Exp(s xi_k) Exp(-s (1 - s) / 2 * dt_k^2 * a_k)

``a_k`` the body acceleration over the segment (the mean of the velocity changes at its two ends, each the
difference of the neighbouring segments' twists over their mid times' distance). The geodesic alone cuts the
corner by ``a dt^2 / 8`` at mid-segment (1.2 mm at 1 m/s^2 on a 10 Hz stream: a bias that does not average out
over the samples, so the fit's sigmas would not cover it); with the correction, interpolation is exact for a
constant acceleration (the 4-point cubic in a vector space), and what remains grows with the jerk's change,
``dt^4``. The body velocity returned is the derivative of the same curve (first order in the twists).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import gtsam
import numpy as np

from graphcal.errors import InputError
from graphcal.transforms import as_transforms

__all__ = ["PoseStream"]


@dataclass(frozen=True)
class PoseStream:
    """Poses with time stamps on one clock.

    Parameters
    ----------
    times : (N,) float
        Time stamps, seconds, strictly increasing (N >= 3).
    poses : (N, 4, 4) float
        The poses at those stamps, metres (rigid transforms; which frames is the caller's: ``base_H_tool`` for a
        robot stream, ``cam_H_target`` for a target stream).
    name : str
        How errors name the stream (``'robot stream'``).
    corrected : bool
        Interpolate with the bend's correction (module docstring); False: the geodesic alone.
    """

    times: np.ndarray
    poses: np.ndarray
    name: str = "stream"
    corrected: bool = True
    _twists: np.ndarray = field(init=False, repr=False, compare=False)
    _accelerations: np.ndarray = field(init=False, repr=False, compare=False)
    _gposes: list = field(init=False, repr=False, compare=False)
    _tlist: list = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        if t.ndim != 1:
            raise InputError(f"{self.name} times", f"must be a 1-D array of seconds, got shape {t.shape}")
        poses = as_transforms(self.poses, f"{self.name} poses")
        if len(poses) != len(t):
            raise InputError(f"{self.name}", f"has {len(t)} time stamps but {len(poses)} poses")
        if len(t) < 3:
            raise InputError(f"{self.name}", f"needs at least 3 time-stamped poses, got {len(t)}")
        if not np.all(np.isfinite(t)):
            k = int(np.flatnonzero(~np.isfinite(t))[0])
            raise InputError(f"{self.name} times", f"time stamp {k} is {t[k]!r}, not a finite number of seconds")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0])
            raise InputError(
                f"{self.name} times",
                f"must increase strictly: sample {k + 1} (t = {t[k + 1]:.6f} s) does not come after sample {k} "
                f"(t = {t[k]:.6f} s); sort the stream or remove repeated stamps",
            )
        t.flags.writeable = False
        poses.flags.writeable = False
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "poses", poses)
        gposes = [gtsam.Pose3(p) for p in poses]
        twists = np.array([gtsam.Pose3.Logmap(a.between(b)) for a, b in zip(gposes[:-1], gposes[1:])])
        object.__setattr__(self, "_twists", twists)
        # (at() runs some 10^5 times per alignment: gtsam poses and a list of stamps spare the conversions)
        object.__setattr__(self, "_gposes", gposes)
        object.__setattr__(self, "_tlist", t.tolist())
        object.__setattr__(self, "_accelerations", _segment_accelerations(t, twists) if self.corrected else None)

    def __len__(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        """Seconds from the first to the last sample."""
        return float(self.times[-1] - self.times[0])

    @property
    def rate(self) -> float:
        """Median sample rate, Hz."""
        return float(1.0 / np.median(np.diff(self.times)))

    @property
    def segment_twists(self) -> np.ndarray:
        """(N-1, 6) ``Log(inv(H_k) H_{k+1})`` of each segment, [rot (rad), trans (m)], body frame."""
        return self._twists

    def body_velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """(N-1,) segment mid times (s) and (N-1, 6) body velocities ``xi_k / dt_k`` (rad/s, m/s) of each segment."""
        dt = np.diff(self.times)
        return 0.5 * (self.times[:-1] + self.times[1:]), self._twists / dt[:, None]

    def rotation_speeds(self, span: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(K,) mid times (s) and rotation speeds (rad/s): the angle between samples ``n`` apart over their time
        step, ``n`` the samples in ``span`` seconds (at least 1: neighbours). A longer baseline divides the noise
        that differencing noisy poses turns into speed by ``n``."""
        n = max(1, int(round(span * self.rate)))
        if n == 1:
            mid, vel = self.body_velocities()
            return mid, np.linalg.norm(vel[:, :3], axis=1)
        n = min(n, len(self.times) - 1)
        r = self.poses[:, :3, :3]
        rel = np.einsum("kji,kjl->kil", r[:-n], r[n:])  # R_k^T R_k+n
        cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        dt = self.times[n:] - self.times[:-n]
        return 0.5 * (self.times[n:] + self.times[:-n]), np.arccos(cos) / dt

    def segment(self, t: float) -> int:
        """Index k of the segment [t_k, t_{k+1}] holding ``t`` (clamped to the first and last segments)."""
        k = bisect.bisect_right(self._tlist, t) - 1
        return min(max(k, 0), len(self._tlist) - 2)

    def contains(self, t) -> np.ndarray:
        """Whether each time ``t`` (s) lies within the stream's first and last stamps."""
        t = np.asarray(t, dtype=float)
        return (t >= self.times[0]) & (t <= self.times[-1])

    def at(self, t: float) -> tuple[gtsam.Pose3, np.ndarray]:
        """The interpolated pose at ``t`` (s, within the stream) and its body velocity (6,) there (rad/s, m/s).

        ``H(t + dt) = H(t) Exp(v dt)`` to first order (exact within a segment).
        """
        k = self.segment(t)
        t0 = self._tlist[k]
        dt = self._tlist[k + 1] - t0
        s = (float(t) - t0) / dt
        xi = self._twists[k]
        pose = self._gposes[k].compose(gtsam.Pose3.Expmap(s * xi))
        if self._accelerations is None:
            return pose, xi / dt
        a = self._accelerations[k]
        bend = gtsam.Pose3.Expmap((-0.5 * s * (1 - s) * dt * dt) * a)
        # d/dt of H_k Exp(s xi) Exp(c(s)) in the body frame: Ad(Exp(-c)) xi / dt + dc/dt (to first order in c).
        velocity = bend.inverse().Adjoint(xi / dt) - ((0.5 - s) * dt) * a
        return pose.compose(bend), velocity

    def bend(self, t) -> np.ndarray:
        """(K, 2) how far the geodesic alone is off at ``times`` (s): ``s (1 - s) / 2 dt^2 |a|``, rotation (rad)
        and translation (m), the correction :meth:`at` applies (zero when not ``corrected``)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self._accelerations is None:
            return np.zeros((len(t), 2))
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        dt = self.times[k + 1] - self.times[k]
        s = (t - self.times[k]) / dt
        a = self._accelerations[k]
        scale = 0.5 * s * (1 - s) * dt**2
        return np.stack([scale * np.linalg.norm(a[:, :3], axis=1), scale * np.linalg.norm(a[:, 3:], axis=1)], axis=1)

    def interpolate(self, times) -> np.ndarray:
        """(K, 4, 4) poses at ``times`` (s), each within the stream."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if not np.all(self.contains(times)):
            bad = times[~self.contains(times)][0]
            raise InputError(
                f"{self.name}",
                f"cannot be interpolated at t = {bad:.6f} s, outside its stamps {self.times[0]:.6f} ... "
                f"{self.times[-1]:.6f} s",
            )
        return np.array([self.at(t)[0].matrix() for t in times]).reshape(-1, 4, 4)


def _segment_accelerations(t: np.ndarray, twists: np.ndarray) -> np.ndarray:
    """(N-1, 6) each segment's body acceleration [rad/s^2, m/s^2]: the mean of the velocity changes at its two
    ends (one at the stream's ends; zero for a stream of one segment)."""
    dt = np.diff(t)
    vel = twists / dt[:, None]
    out = np.zeros_like(vel)
    if len(vel) < 2:
        return out
    mid = 0.5 * (t[:-1] + t[1:])
    at_samples = np.diff(vel, axis=0) / np.diff(mid)[:, None]  # at samples 1 .. N-2
    out[:-1] += at_samples  # segment k's right end is sample k+1
    out[1:] += at_samples  # its left end is sample k
    count = np.full(len(vel), 2.0)
    count[0] = count[-1] = 1.0
    return out / count[:, None]
