"""The reference integrator's contact-mode rules (wormsim.switching) on hand-made switching states: what each node
is tried as, which velocities are held, and the order in which overloaded stuck nodes are released."""

from __future__ import annotations

import numpy as np

from wormsim.contact import AIR, COULOMB, SLIP_BACKWARD, SLIP_FORWARD, SMOOTH, STICK
from wormsim.switching import STICK_TOLERANCE, settle_contact


def _never_called(*_):
    raise AssertionError("the smooth law or an unloaded state needs no static test")


def test_under_smooth_friction_every_contact_slides_and_nothing_is_held():
    velocity = np.array([[0.0, 0.3, -0.2, 0.0]])
    before = velocity.copy()
    new = settle_contact(
        np.array([-1.0, 2.0, 0.5, 0.0]),  # air, contact, contact, on the surface (not in contact)
        np.array([STICK, AIR, SLIP_BACKWARD, SLIP_FORWARD]),
        SMOOTH,
        velocity,
        slide_ended=np.ones(4, dtype=bool),
        slide_mode=SLIP_BACKWARD,
        motion_of=_never_called,
        static_excess_of=_never_called,
        release=_never_called,
    )
    assert new.tolist() == [AIR, SLIP_FORWARD, SLIP_FORWARD, AIR]
    assert np.array_equal(velocity, before)


def test_landing_stuck_and_run_out_nodes_are_tried_as_stuck_and_held():
    # one node each: airborne; landing at rest; landing while sliding; stuck; sliding on; slide ran out
    indicator = np.array([-3.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    mode = np.array([AIR, AIR, AIR, STICK, SLIP_FORWARD, SLIP_BACKWARD])
    velocity = np.array([[0.4, 0.0, 0.2, 1e-3, 0.5, 1e-13], [0.1, 0.0, -0.1, 0.0, 0.0, 0.0]])
    ended = np.array([False, False, False, False, False, True])
    slides = np.array([9, 9, SLIP_BACKWARD, 9, SLIP_FORWARD, 9])
    trials = []

    def motion_of(trial):
        trials.append(trial.copy())
        return "motion"

    new = settle_contact(
        indicator,
        mode,
        COULOMB,
        velocity,
        slide_ended=ended,
        slide_mode=slides,
        motion_of=motion_of,
        static_excess_of=lambda motion, i: -1.0,  # every stuck node holds
        release=_never_called,
    )
    assert new.tolist() == [AIR, STICK, SLIP_BACKWARD, STICK, SLIP_FORWARD, STICK]
    assert new.dtype == np.int64
    held = new == STICK
    assert np.all(velocity[:, held] == 0.0)
    assert np.array_equal(velocity[:, ~held], [[0.4, 0.2, 0.5], [0.1, -0.1, 0.0]])
    assert len(trials) == 1 and np.array_equal(trials[0], new)


def test_the_worst_overloaded_node_is_released_first_and_the_others_checked_again():
    """Three stuck nodes over their static limit by 0.5, 2 and 0.3 N; releasing the worst (node 1) loads node 0
    further and relieves node 2: node 0 goes next, then node 2 holds."""
    n = 3

    def excess_of(motion, i):
        released = motion["released"]
        if not released:
            return [0.5, 2.0, 0.3][i]
        return {0: 0.8, 2: -0.1}[i]

    order = []

    def release(motion, j):
        order.append(j)
        return SLIP_FORWARD if j == 1 else SLIP_BACKWARD

    new = settle_contact(
        np.ones(n),
        np.full(n, STICK),
        COULOMB,
        np.zeros((2, n)),
        slide_ended=np.zeros(n, dtype=bool),
        slide_mode=SLIP_FORWARD,
        motion_of=lambda trial: {"released": [i for i in range(n) if trial[i] != STICK]},
        static_excess_of=excess_of,
        release=release,
    )
    assert order == [1, 0]
    assert new.tolist() == [SLIP_BACKWARD, SLIP_FORWARD, STICK]


def test_a_stuck_node_holds_up_to_the_stick_tolerance():
    for excess, expected in ((STICK_TOLERANCE, STICK), (2 * STICK_TOLERANCE, SLIP_FORWARD)):
        new = settle_contact(
            np.ones(1),
            np.full(1, STICK),
            COULOMB,
            np.zeros((1, 1)),
            slide_ended=np.zeros(1, dtype=bool),
            slide_mode=SLIP_FORWARD,
            motion_of=lambda trial: None,
            static_excess_of=lambda motion, i, e=excess: e,
            release=lambda motion, j: SLIP_FORWARD,
        )
        assert new.tolist() == [expected]
