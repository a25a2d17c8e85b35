"""
The audit of how fast and how hard a drone flies: speed and acceleration limits.

Uses nothing of the planner: only the curve's own answers (positions,
velocities, accelerations), densely sampled. The curve is sampled every
``DYNAMICS_DT_S`` [s] and just before and after each of its breakpoints
(where pieces meet and the acceleration may jump). Its velocities must agree
with its own positions (the mean speed between any two samples, the two
sides of a breakpoint too, cannot exceed the larger sampled speed by more
than the acceleration allows, give or take ``POSITION_TOL_M`` [m]), and they
may change between two samples no faster than the acceleration limit allows
(give or take ``VELOCITY_TOL_MPS`` [m/s]): a curve cannot pass by jumping
between samples or by misreporting its derivatives. Every position,
velocity and acceleration sampled must be finite. A plan read from JSON has
positions only: speed is judged from them.
"""

from typing import List, Optional, Tuple

import numpy as np

#: Sample times [s], positions [m], velocities [m/s] and accelerations [m/s^2] of a curve.
Kinematics = Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

DYNAMICS_DT_S = 0.05
MAX_SAMPLES = 200000
_REL_TOL = 1e-6
_EDGE_S = 1e-7
#: What a curve may move between two samples beyond what its velocities allow [m]:
#: the rounding of positions computed by different pieces.
POSITION_TOL_M = 1e-6
#: What a curve's velocity may change between two samples beyond what the
#: acceleration limit allows [m/s]: the rounding of velocities of different pieces.
VELOCITY_TOL_MPS = 1e-6


def dynamic_times(curve, dt: float = DYNAMICS_DT_S) -> np.ndarray:
    """
    Return the audit's sample times [s] of ``curve``: a grid and both sides of breakpoints.

    The grid step is ``dt``, coarser only for flights over ``MAX_SAMPLES * dt``
    (hours long), so that the audit's memory stays bounded.
    """
    end = float(curve.arrival_s)
    dt = max(dt, end / MAX_SAMPLES)
    grid = np.append(np.arange(0.0, end, dt), end)
    breaks = np.asarray(curve.breakpoints_t, dtype=float)
    times = np.clip(np.concatenate([grid, breaks - _EDGE_S, breaks + _EDGE_S]), 0.0, end)
    # np.unique's answer from three sorted runs: a stable sort merges them
    times.sort(kind='stable')
    if not len(times) or times[-1] != times[-1]:
        return np.unique(times)         # nan (sorted last): np.unique keeps one
    keep = np.empty(len(times), dtype=bool)
    keep[0] = True
    np.not_equal(times[1:], times[:-1], out=keep[1:])
    return times[keep]


def dynamic_samples(curve) -> Kinematics:
    """
    Return ``(t [s], positions [m], velocities [m/s], accelerations [m/s^2])`` of ``curve``.

    At the audit's sample times (:func:`dynamic_times`), from one call of the
    curve's ``kinematics``.
    """
    t = dynamic_times(curve)
    xy, velocity, acceleration = (np.asarray(a, dtype=float) for a in curve.kinematics(t))
    return t, xy, velocity, acceleration


def check_dynamics(name: str, curve, max_speed: float, max_accel: float,
                   min_speed: float = 0.0,
                   samples: Optional[Kinematics] = None) -> List[str]:
    """
    Return the violations of the speed and acceleration limits by one drone's curve.

    ``samples`` are its :func:`dynamic_samples` when known.
    """
    t, xy, velocity, acceleration = dynamic_samples(curve) if samples is None else samples
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    accel = np.hypot(acceleration[:, 0], acceleration[:, 1])
    out = []
    # >= 0 or nan: all are finite when the largest is
    fastest, hardest = float(speed.max()), float(accel.max())
    if not (np.isfinite(fastest) and np.isfinite(hardest)):
        return [f'{name}: non-finite velocity or acceleration']
    if fastest > max_speed * (1.0 + _REL_TOL) + 1e-9:
        k = int(np.argmax(speed))
        out.append(f'{name}: flies at {speed[k]:.3f} m/s at t = {t[k]:.2f} s, faster than '
                   f'max_speed_mps {max_speed:g}')
    if hardest > max_accel * (1.0 + _REL_TOL) + 1e-9:
        k = int(np.argmax(accel))
        out.append(f'{name}: accelerates at {accel[k]:.3f} m/s^2 at t = {t[k]:.2f} s, more '
                   f'than max_accel_mps2 {max_accel:g}')
    if min_speed > 0.0:
        flying = (t > 0.0) & (t < curve.arrival_s)
        started = np.maximum.accumulate(speed >= min_speed * (1.0 - _REL_TOL))
        slow = flying & started & (speed < min_speed * (1.0 - _REL_TOL) - 1e-9)
        if slow.any():
            k = int(np.argmax(slow))
            out.append(f'{name}: slows to {speed[k]:.3f} m/s at t = {t[k]:.2f} s, below '
                       f'min_speed_mps {min_speed:g}')
    if not np.isfinite(xy).all():
        k = int(np.argmax(~np.isfinite(xy).all(axis=1)))
        return out + [f'{name}: non-finite position at t = {t[k]:.6g} s']
    # between every two samples, the two sides of a breakpoint too (a jump there is no
    # less a jump): no farther than its velocities and the acceleration limit allow
    dt = np.diff(t)             # > 0: the times are strictly increasing
    step = np.diff(xy, axis=0)
    moved = np.hypot(step[:, 0], step[:, 1])
    allowed = (np.maximum(speed[:-1], speed[1:]) + 0.25 * max_accel * dt + 1e-6) * dt \
        + POSITION_TOL_M
    if np.any(moved > allowed):
        k = int(np.argmax(moved - allowed))
        out.append(f'{name}: moves {moved[k] / dt[k]:.3f} m/s between samples near t = '
                   f'{t[k]:.2f} s ({moved[k]:.3g} m in {dt[k]:.3g} s), faster than its own '
                   'velocities say')
    # and its velocity changes no faster than the acceleration limit allows, whatever
    # accelerations it reports
    change = np.diff(velocity, axis=0)
    turned = np.hypot(change[:, 0], change[:, 1])
    possible = max_accel * (1.0 + _REL_TOL) * dt + VELOCITY_TOL_MPS
    if np.any(turned > possible):
        k = int(np.argmax(turned - possible))
        out.append(f'{name}: its velocity changes by {turned[k]:.3g} m/s in {dt[k]:.3g} s near '
                   f't = {t[k]:.2f} s, more than max_accel_mps2 {max_accel:g} allows')
    return out


def check_sampled_speed(name: str, t: np.ndarray, xy: np.ndarray, max_speed: float,
                        max_accel: Optional[float] = None) -> List[str]:
    """Return a violation when samples (a plan from JSON) move faster than ``max_speed``."""
    dt = np.diff(t)
    if len(dt) == 0:
        return []
    mean = np.hypot(*np.diff(xy, axis=0).T) / np.maximum(dt, 1e-12)
    if mean.max() > max_speed * (1.0 + _REL_TOL) + 1e-6:
        k = int(np.argmax(mean))
        return [f'{name}: moves {mean[k]:.3f} m/s between samples near t = {t[k]:.2f} s, '
                f'faster than max_speed_mps {max_speed:g}']
    return []
