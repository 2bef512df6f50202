"""The person's motion: joint angles and shoulder displacement per frame, smoothed, differentiated.

The person is the motion source. A recording gives, per frame, the person's joint
angles q_h (the closed-form IK of the subject-scaled arm through the measured elbow,
wrist and hand, :func:`exo_ctrl.mocap.human_arm.human_joint_angles`) and the
displacement d of the shoulder centre from its mean; both are low-passed (zero-lag
Butterworth), fitted with cubic splines and differentiated, and sampled on the
simulator's grid (every half period, for RK4's midpoints). The person's segment poses
are the forward kinematics of the person's arm at q_h, shifted by d: the upper arm,
forearm and hand, and on them the three cuff points the straps hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.interaction.anthropometry import PersonArm

FloatArray = npt.NDArray[np.float64]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True, eq=False)
class PersonMotion:
    """The person's prescribed motion on the simulator's half-period grid.

    Attributes:
        dt: Control period [s]; samples are every dt / 2 from t = 0.
        q, v, a: Joint angles [rad], rates, accelerations of the person's arm, (K, 7).
        d, d_dot, d_ddot: Shoulder centre displacement from its mean [m], world, and its
            derivatives, (K, 3).
        swivel: The person's swivel angle [rad], (K,) (unwrapped), about their own shoulder.
        swivel_at_base: The swivel of the person's elbow and wrist centres seen from the
            exoskeleton's (fixed) shoulder centre [rad], (K,): where the robot's elbow must
            be to sit on the person's (equal to ``swivel`` when d = 0).
        p_elbow: The person's elbow centre in the world [m], (K, 3).
        cuff_frames: Names of the cuff frames, (C,).
        R_cuff, p_cuff: The person's cuff frames in the world, (K, C, 3, 3), (K, C, 3).
        v_cuff, w_cuff: Their origins' velocities and angular velocities, world, (K, C, 3).
    """

    dt: float
    q: FloatArray
    v: FloatArray
    a: FloatArray
    d: FloatArray
    d_dot: FloatArray
    d_ddot: FloatArray
    swivel: FloatArray
    swivel_at_base: FloatArray
    p_elbow: FloatArray
    cuff_frames: tuple[str, ...]
    R_cuff: FloatArray
    p_cuff: FloatArray
    v_cuff: FloatArray
    w_cuff: FloatArray

    @property
    def duration(self) -> float:
        """Length of the motion [s]."""
        return 0.5 * self.dt * (self.q.shape[0] - 1)

    @property
    def periods(self) -> int:
        """Whole control periods in the motion."""
        return (self.q.shape[0] - 1) // 2

    def truncated(self, duration: float) -> PersonMotion:
        """The first ``duration`` seconds (whole periods) of the motion."""
        K = min(2 * int(round(duration / self.dt)) + 1, self.q.shape[0])
        return PersonMotion(self.dt, *(getattr(self, n)[:K] for n in (
            "q", "v", "a", "d", "d_dot", "d_ddot", "swivel", "swivel_at_base", "p_elbow")),
            self.cuff_frames, self.R_cuff[:K], self.p_cuff[:K], self.v_cuff[:K],
            self.w_cuff[:K])

    def aligned_start(self, arm: object) -> FloatArray:
        """The exoskeleton configuration that sits on the person at t = 0 [rad], (7,).

        The closed-form IK of ``arm`` at the person's hand pose (shifted by d) and
        :attr:`swivel_at_base`, nearest to the person's q; the person's q where the hand is
        not a cuff or the IK fails.
        """
        from exo_ctrl.exceptions import ExoCtrlError
        from exo_ctrl.ik.closed_form import solve_ik

        name = arm.model.frames[arm.tool_frame_id].name  # type: ignore[attr-defined]
        if name not in self.cuff_frames:
            return self.q[0].copy()
        c = self.cuff_frames.index(name)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R_cuff[0, c], self.p_cuff[0, c]
        try:
            return np.asarray(solve_ik(arm, T, float(self.swivel_at_base[0]), q_ref=self.q[0],
                                       respect_limits=False).q, dtype=np.float64)
        except ExoCtrlError:
            return self.q[0].copy()

    def index(self, t: float) -> int:
        """Grid index of time ``t`` [s] (nearest half period, clipped into the motion)."""
        k = int(round(2.0 * t / self.dt))
        return min(max(k, 0), self.q.shape[0] - 1)

    @classmethod
    def from_samples(cls, person: PersonArm, t: npt.ArrayLike, q: npt.ArrayLike,
                     d: npt.ArrayLike | None = None, swivel: npt.ArrayLike | None = None, *,
                     dt: float = 1e-3, cutoff_hz: float | None = 6.0,
                     cuff_frames: tuple[str, ...] = ("upper_arm_cuff", "forearm_cuff", "hand")
                     ) -> PersonMotion:
        """Smooth, differentiate and resample recorded (or synthetic) joint angles.

        Args:
            person: The person's arm.
            t: Sample times [s], increasing, (N,) (N >= 4).
            q: Joint angles [rad], (N, 7), finite (unwrapped here).
            d: Shoulder displacement [m], (N, 3); None: zero.
            swivel: Swivel angle [rad], (N,); None: computed from q.
            dt: Control period [s] of the grid.
            cutoff_hz: Zero-lag 2nd-order Butterworth cutoff [Hz]; None: no filter.
            cuff_frames: The person's cuff frames (frames of ``person.arm``).

        Raises:
            InvalidInputError: Shapes, non-finite values, non-increasing times.
        """
        from scipy.interpolate import CubicSpline

        ts = np.asarray(t, dtype=np.float64)
        qs = np.asarray(q, dtype=np.float64)
        n = ts.shape[0] if ts.ndim == 1 else 0
        if n < 4 or qs.shape != (n, 7) or not np.all(np.isfinite(qs)) or \
                not np.all(np.diff(ts) > 0.0):
            raise InvalidInputError(f"need >= 4 increasing times and finite q of shape (N, 7), "
                                    f"got t {ts.shape}, q {qs.shape}", name="q")
        ds = np.zeros((n, 3)) if d is None else np.asarray(d, dtype=np.float64)
        if ds.shape != (n, 3) or not np.all(np.isfinite(ds)):
            raise InvalidInputError(f"d must be finite, shape ({n}, 3)", name="d")
        qs = np.unwrap(qs, axis=0)
        sw = None
        if swivel is not None:
            sw = np.unwrap(np.asarray(swivel, dtype=np.float64))
            if sw.shape != (n,) or not np.all(np.isfinite(sw)):
                raise InvalidInputError(f"swivel must be finite, shape ({n},)", name="swivel")
        if cutoff_hz is not None:
            from scipy.signal import butter, filtfilt

            fs = 1.0 / float(np.median(np.diff(ts)))
            if cutoff_hz >= 0.5 * fs:
                raise InvalidInputError(f"cutoff {cutoff_hz} Hz is above Nyquist ({0.5 * fs} Hz)",
                                        name="cutoff_hz", value=cutoff_hz)
            b, a = butter(2, cutoff_hz / (0.5 * fs))
            pad = min(3 * max(len(a), len(b)), n - 1)
            qs = filtfilt(b, a, qs, axis=0, padlen=pad)
            ds = filtfilt(b, a, ds, axis=0, padlen=pad)
            if sw is not None:
                sw = filtfilt(b, a, sw, padlen=pad)
        duration = float(ts[-1] - ts[0])
        periods = int(math.floor(duration / dt + 1e-9))
        grid = ts[0] + 0.5 * dt * np.arange(2 * periods + 1)
        sq, sd = CubicSpline(ts, qs, axis=0), CubicSpline(ts, ds, axis=0)
        Q, V, A = sq(grid), sq(grid, 1), sq(grid, 2)
        D, Dd, Ddd = sd(grid), sd(grid, 1), sd(grid, 2)
        model = person.model
        data = model.createData()
        fids = [model.getFrameId(f) for f in cuff_frames]
        K, C = grid.shape[0], len(fids)
        R = np.empty((K, C, 3, 3))
        P = np.empty((K, C, 3))
        Vc = np.empty((K, C, 3))
        Wc = np.empty((K, C, 3))
        for k in range(K):
            pin.forwardKinematics(model, data, Q[k], V[k])
            for c, f in enumerate(fids):
                M = pin.updateFramePlacement(model, data, f)
                R[k, c] = M.rotation
                P[k, c] = M.translation + D[k]
                tw = pin.getFrameVelocity(model, data, f, _LWA)
                Vc[k, c] = tw.linear + Dd[k]
                Wc[k, c] = tw.angular
        from exo_ctrl.kinematics import joint_centers
        from exo_ctrl.swivel import swivel_angle, swivel_from_points

        if sw is None:
            SW = np.unwrap(np.asarray(swivel_angle(person.arm, Q), dtype=np.float64))
        else:
            SW = CubicSpline(ts, sw)(grid)
        c = joint_centers(person.arm, Q)
        S0 = np.repeat(np.asarray(person.arm.p_world_shoulder)[None], K, axis=0)
        SB = np.unwrap(np.asarray(swivel_from_points(S0, c.elbow + D, c.wrist + D,
                                                     person.arm.down), dtype=np.float64))
        out = cls(float(dt), Q, V, A, D, Dd, Ddd, SW, SB, c.elbow + D, tuple(cuff_frames), R,
                  P, Vc, Wc)
        for name in ("q", "v", "a", "d", "d_dot", "d_ddot", "swivel", "swivel_at_base", "p_elbow",
                     "R_cuff", "p_cuff", "v_cuff", "w_cuff"):
            getattr(out, name).setflags(write=False)
        return out
