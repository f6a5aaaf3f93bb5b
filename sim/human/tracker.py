"""An RGB-D skeleton tracker: camera frame, noise, jitter and dropped frames.

The camera stands across the table facing the person. Joint positions are expressed in the
camera frame (x to the image right, y down, z along the optical axis, metres), as depth-camera
skeleton trackers report them. Measurement errors: white noise (larger in depth and at the
hands), a slowly wandering correlated error per joint, rare short jumps of single joints
(tracking glitches), and dropped frames, which are missing from the output (their time stamps
are skipped) rather than filled in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.human.skeleton import JOINT_NAMES

__all__ = ["Camera", "TrackerNoise", "joint_channels", "observe"]


def joint_channels() -> tuple[str, ...]:
    """Channel names ``<joint>_x``, ``_y``, ``_z`` in `JOINT_NAMES` order."""
    return tuple(f"{j}_{a}" for j in JOINT_NAMES for a in "xyz")


@dataclass(frozen=True)
class Camera:
    """A pinhole-free camera pose (only the frame matters for 3-D joints).

    Parameters
    ----------
    position : tuple of float
        World position of the optical centre, m.
    target : tuple of float
        World point on the optical axis.
    """

    position: tuple[float, float, float] = (0.0, 1.7, 1.25)
    target: tuple[float, float, float] = (0.0, 0.0, 0.85)

    def rotation(self) -> np.ndarray:
        """World-to-camera rotation, shape (3, 3) (rows are the camera axes in the world)."""
        z = np.asarray(self.target, float) - np.asarray(self.position, float)
        z /= np.linalg.norm(z)
        up = np.array([0.0, 0.0, 1.0])
        x = np.cross(z, up)  # image right
        x /= np.linalg.norm(x)
        y = np.cross(z, x)  # image down
        return np.stack([x, y, z])

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """Map world points of shape (..., 3) to the camera frame."""
        return (np.asarray(points, float) - np.asarray(self.position, float)) @ self.rotation().T


@dataclass(frozen=True)
class TrackerNoise:
    """Error model of the tracker; ``TrackerNoise.none()`` gives exact data.

    Parameters
    ----------
    sigma_xy, sigma_depth : float
        White-noise standard deviation across and along the optical axis, m.
    hand_factor : float
        Multiplier on the noise of wrists and hands.
    drift_sigma, drift_corr : float
        Stationary standard deviation (m) and per-frame correlation of the wandering error.
    glitch_prob : float
        Per joint and frame probability that a glitch (a jump of `glitch_size` m lasting 1-3
        frames) starts.
    glitch_size : float
        Typical glitch magnitude, m.
    drop_prob : float
        Probability that a frame is dropped.
    """

    sigma_xy: float = 0.004
    sigma_depth: float = 0.008
    hand_factor: float = 1.8
    drift_sigma: float = 0.004
    drift_corr: float = 0.9
    glitch_prob: float = 0.002
    glitch_size: float = 0.04
    drop_prob: float = 0.015

    @classmethod
    def none(cls) -> TrackerNoise:
        """Return an exact tracker (no noise, no glitches, no drops)."""
        return cls(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def observe(
    joints_world: np.ndarray,
    camera: Camera,
    noise: TrackerNoise,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Turn exact world joint positions into tracker output.

    Parameters
    ----------
    joints_world : ndarray of shape (n_samples, n_joints, 3)
        Exact joint positions in the world frame.
    camera : Camera
        Camera pose.
    noise : TrackerNoise
        Error model.
    rng : numpy.random.Generator
        Source of randomness (drawn in a fixed order, so a seed fixes the output).

    Returns
    -------
    data : ndarray of shape (n_kept, n_joints * 3)
        Noisy camera-frame coordinates of the kept frames, joint-major (x, y, z per joint).
    kept : ndarray of shape (n_kept,) of int
        Indices of the frames that were not dropped.
    """
    n, j, _ = joints_world.shape
    cam = camera.to_camera(joints_world)
    factor = np.ones(j)
    for k, name in enumerate(JOINT_NAMES):
        if name.startswith(("wrist", "hand")):
            factor[k] = noise.hand_factor
    sig = np.array([noise.sigma_xy, noise.sigma_xy, noise.sigma_depth])
    white = rng.normal(size=(n, j, 3)) * sig * factor[None, :, None]
    # AR(1) wandering error with stationary std drift_sigma.
    eps = rng.normal(size=(n, j, 3)) * noise.drift_sigma * np.sqrt(1 - noise.drift_corr**2)
    drift = np.empty_like(eps)
    prev = rng.normal(size=(j, 3)) * noise.drift_sigma
    for i in range(n):
        prev = noise.drift_corr * prev + eps[i]
        drift[i] = prev
    glitch = np.zeros((n, j, 3))
    starts = rng.random((n, j)) < noise.glitch_prob
    lengths = rng.integers(1, 4, size=(n, j))
    jumps = rng.normal(size=(n, j, 3)) * noise.glitch_size
    for i, k in zip(*np.nonzero(starts), strict=True):
        glitch[i : i + lengths[i, k], k] += jumps[i, k]
    out = cam + white + drift + glitch
    keep: np.ndarray = np.asarray(rng.random(n) >= noise.drop_prob)
    keep[0] = True  # a recording starts when the tracker first sees the person
    kept = np.flatnonzero(keep)
    return out[kept].reshape(kept.size, j * 3), kept
