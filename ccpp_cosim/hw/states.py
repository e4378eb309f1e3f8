"""Rig states and the transitions the protocol allows (both ends use this table).

``IDLE``: outputs safe (motor disabled, v_ref 0, no step pulses: actuators held), accepts HELLO,
ARM, SAFE, CLEAR_FAULT, HEARTBEAT (answered with TELEMETRY in every state) and GET_COUNTERS
(answered with COUNTERS in every state). ``ARMED``: still
safe, watchdog running, waits for the first COMMAND.
``RUNNING``: applies commands. ``FAULT``: outputs safe until CLEAR_FAULT; entered on a watchdog
trip or a refused command. SAFE from ARMED or RUNNING returns to IDLE.
"""

from __future__ import annotations

from enum import IntEnum

from ccpp_cosim.hw.protocol import MsgType


class RigState(IntEnum):
    IDLE = 0
    ARMED = 1
    RUNNING = 2
    FAULT = 3


#: (state, request) → state after the request is accepted; pairs not listed are refused (NACK).
TRANSITIONS: dict[tuple[RigState, MsgType], RigState] = {
    (RigState.IDLE, MsgType.HELLO): RigState.IDLE,
    (RigState.ARMED, MsgType.HELLO): RigState.IDLE,
    (RigState.RUNNING, MsgType.HELLO): RigState.IDLE,
    (RigState.FAULT, MsgType.HELLO): RigState.FAULT,
    (RigState.IDLE, MsgType.ARM): RigState.ARMED,
    (RigState.ARMED, MsgType.ARM): RigState.ARMED,
    (RigState.ARMED, MsgType.COMMAND): RigState.RUNNING,
    (RigState.RUNNING, MsgType.COMMAND): RigState.RUNNING,
    (RigState.IDLE, MsgType.SAFE): RigState.IDLE,
    (RigState.ARMED, MsgType.SAFE): RigState.IDLE,
    (RigState.RUNNING, MsgType.SAFE): RigState.IDLE,
    (RigState.FAULT, MsgType.SAFE): RigState.FAULT,
    (RigState.FAULT, MsgType.CLEAR_FAULT): RigState.IDLE,
    (RigState.IDLE, MsgType.CLEAR_FAULT): RigState.IDLE,
    (RigState.IDLE, MsgType.HEARTBEAT): RigState.IDLE,
    (RigState.ARMED, MsgType.HEARTBEAT): RigState.ARMED,
    (RigState.RUNNING, MsgType.HEARTBEAT): RigState.RUNNING,
    (RigState.FAULT, MsgType.HEARTBEAT): RigState.FAULT,
    **{(state, MsgType.GET_COUNTERS): state for state in RigState},
}

#: States whose outputs may drive the motor or the actuators; every other state is safe.
LIVE_STATES = frozenset({RigState.RUNNING})
#: States in which the rig watchdog runs (the host has taken control).
WATCHED_STATES = frozenset({RigState.ARMED, RigState.RUNNING})


def next_state(state: RigState, request: MsgType) -> RigState | None:
    """The state after ``request``, or None if the rig must refuse it."""
    return TRANSITIONS.get((state, request))
