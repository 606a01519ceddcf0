"""A leg-simulator backend built on the plain NumPy reference, one leg at a time.

:class:`ReferenceLegSimulator` is a :class:`~slampilot.sim.simulator.LegSimulator` whose
:meth:`~ReferenceLegSimulator.advance` loops over the legs of a batch with
:func:`slampilot.models.reference.run_leg` (dense matrices in landmark order, the Joseph-form
update).  It is slow -- tens of legs a second -- and exists to be obviously right: the backend
contract (:mod:`slampilot.sim.contract`) holds the compiled engine and the torch backend to it.

The batch state is slot-ordered (:mod:`slampilot.models.ekf`), the reference filter landmark
ordered: each leg's filter is converted to landmark order before the leg and back after it,
with the landmarks first seen during the leg taking the next free slots in the order the
kernel gives them (order of first sight; within one step, landmark order).
"""

from __future__ import annotations

import numpy as np

from ..errors import SlampilotError
from ..models.ekf import landmark_order_index, to_landmark_order
from ..models.motion import OdometryModel
from ..models.reference import ReferenceEKF, run_leg
from ..models.sensor import RangeBearingSensor
from .arrays import LegResultArrays, Recording
from .params import kernel_params
from .simulator import LegSimulator


class ReferenceLegSimulator(LegSimulator):
    """Drives batches of legs with the NumPy reference, leg after leg.

    The reference reads the controller, sensor and true-motion parameters from the config, so
    ``params`` and ``coef_true`` must be the config's (:meth:`advance` refuses otherwise); the
    filter's motion model is ``coef_filter``.  ``threads`` is ignored.

    Examples
    --------
    >>> import numpy as np
    >>> from slampilot import BatchState, Config, Scenarios
    >>> from slampilot.sim.reference_backend import ReferenceLegSimulator
    >>> cfg = Config()
    >>> sc = Scenarios.sample(cfg, seed=0, count=2, legs=1)
    >>> out = ReferenceLegSimulator(cfg).run(BatchState.fresh(cfg, sc), sc, 0, [-1, 5])
    >>> out.steps.shape, bool(out.failed.any())
    ((2,), False)
    """

    def advance(self, state, legs, record: bool = False):
        """:meth:`LegSimulator.advance` with :func:`~slampilot.models.reference.run_leg`, one leg
        at a time; ``state`` is updated in place."""
        if self.params != kernel_params(self.cfg) or not np.array_equal(
                self.coef_true, OdometryModel.from_config(self.cfg.noise).as_array()):
            raise SlampilotError("the reference backend reads its parameters from the config: "
                                 "params and coef_true must be the config's")
        if legs.noise_keys.shape[0] > 0:
            raise SlampilotError(f"{type(self).__name__} reads noise tables, not counter keys: "
                                 f"drive Scenarios with LegSimulator.run, or pass "
                                 f"Scenarios.as_tables()")
        B = len(state)
        out = LegResultArrays(np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.bool_),
                              np.zeros(B))
        rec = Recording.empty(B, self.max_steps, record)
        filter_motion = OdometryModel(*(float(x) for x in self.coef_filter))
        R = RangeBearingSensor.from_config(self.cfg.sensor).R
        lm_index, noise_index = np.asarray(legs.lm_index), np.asarray(legs.noise_index)
        leg_index = np.asarray(legs.leg_index)
        for b in range(B):
            ekf = _to_reference(state, b, filter_motion, R, self.cfg.noise.filter_scale,
                                self.cfg.filter.kind)
            order = list(np.nonzero(state.slot_of[b] >= 0)[0][np.argsort(
                state.slot_of[b][state.slot_of[b] >= 0])])  # landmarks by slot
            on_step = _StepHook(ekf, order, rec if record else None, b)
            pose, steps, failed, dist = run_leg(
                self.cfg, state.true_pose[b].copy(), ekf, legs.landmarks[lm_index[b]],
                legs.waypoints[b], int(legs.actions[b]), self.action_params,
                legs.eps_motion[noise_index[b], leg_index[b]],
                legs.eps_meas[noise_index[b], leg_index[b]], on_step=on_step)
            state.true_pose[b] = pose
            _from_reference(state, b, ekf, order)
            out.steps[b], out.failed[b], out.distance[b] = steps, failed, dist
        return out, rec


def _to_reference(state, b: int, motion: OdometryModel, R, noise_scale: float,
                  kind: str) -> ReferenceEKF:
    """Filter ``b`` of the slot-ordered batch ``state`` as a landmark-ordered reference filter
    (unseen landmarks: zero mean, zero rows and columns)."""
    N = state.slot_of.shape[1]
    ekf = ReferenceEKF(N, motion, R, state.mu[b, :3], state.P[b, :3, :3], noise_scale, kind)
    ekf.sensed = bool(state.sensed[b])
    mean, cov = to_landmark_order(state.mu[b], state.P[b], state.slot_of[b])
    ekf.mu = np.where(np.isnan(mean), 0.0, mean)
    ekf.P = cov
    ekf.seen = state.slot_of[b] >= 0
    return ekf


def _from_reference(state, b: int, ekf: ReferenceEKF, order) -> None:
    """Write the reference filter back into slot ``b`` of ``state``: landmark ``order[s]``
    in slot ``s``, the unused slots exactly zero."""
    N = state.slot_of.shape[1]
    slot_of = np.full(N, -1, dtype=np.int64)
    slot_of[np.asarray(order, dtype=np.int64)] = np.arange(len(order))
    lm_of_slot = np.full(N, -1, dtype=np.int64)
    lm_of_slot[:len(order)] = order
    idx = landmark_order_index(slot_of)  # landmark-order index -> slot-order index
    ok = idx >= 0
    mu = np.zeros_like(state.mu[b])
    P = np.zeros_like(state.P[b])
    mu[idx[ok]] = ekf.mu[ok]
    P[np.ix_(idx[ok], idx[ok])] = ekf.P[np.ix_(ok, ok)]
    state.mu[b], state.P[b] = mu, P
    state.slot_of[b], state.lm_of_slot[b], state.n_seen[b] = slot_of, lm_of_slot, len(order)
    state.sensed[b] = ekf.sensed


class _StepHook:
    """``run_leg``'s per-step callback: the slot order of first sightings, and the recording."""

    def __init__(self, ekf: ReferenceEKF, order: list, rec: Recording | None, b: int):
        self.ekf = ekf
        self.seen = ekf.seen.copy()
        self.order = order
        self.rec = rec
        self.b = b

    def __call__(self, steps: int, pose, ekf: ReferenceEKF) -> None:
        new = np.nonzero(ekf.seen & ~self.seen)[0]  # first seen this step, in landmark order
        self.order.extend(int(j) for j in new)
        self.seen = ekf.seen.copy()
        if self.rec is not None and steps < self.rec.true_path.shape[1]:
            self.store(steps, pose)

    def store(self, step: int, pose) -> None:
        """Record step ``step``: true pose, estimate and pose covariance (the pose block is the
        same in landmark and slot order)."""
        self.rec.true_path[self.b, step] = pose
        self.rec.est_path[self.b, step] = self.ekf.mu[:3]
        self.rec.pose_covs[self.b, step] = self.ekf.P[:3, :3]
