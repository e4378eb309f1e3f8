"""Speed as the rig measures it: from the time between Hall edges (compiled).

Three Hall sensors give six edges per electrical revolution, 6·p per mechanical revolution
(36 for 6 pole pairs). The estimate is 60° electrical / (p · the last edge-to-edge interval),
signed by the direction of the last sector change. Between edges, once the time since the last
edge exceeds the last interval, the estimate falls as 1/elapsed (a slowing rotor cannot be faster
than the next, still missing, edge allows); after ``hall_timeout`` without an edge it reads zero.
"""

from __future__ import annotations

from ccpp_cosim.bldc.jit import kernel
from ccpp_cosim.bldc.commutation import SECTOR_WIDTH
from ccpp_cosim.bldc.layout import P_HALL_TIMEOUT, P_PP, X_EDGE_PERIOD, X_EDGE_SIGN, X_T_EDGE


@kernel
def record_edge(x, old_sector: int, new_sector: int, t_edge: float) -> None:
    """Register a Hall edge at ``t_edge`` [s] between two sectors (state ``x`` updated)."""
    step = (new_sector - old_sector) % 6
    x[X_EDGE_SIGN] = 1.0 if step <= 3 else -1.0
    if x[X_T_EDGE] >= 0.0:
        x[X_EDGE_PERIOD] = t_edge - x[X_T_EDGE]
    x[X_T_EDGE] = t_edge


@kernel
def hall_speed(x, p, t: float) -> float:
    """Mechanical speed [rad/s] estimated from the Hall edges, as read at time ``t`` [s]."""
    period = x[X_EDGE_PERIOD]
    if x[X_T_EDGE] < 0.0 or period <= 0.0:
        return 0.0
    elapsed = t - x[X_T_EDGE]
    if elapsed > p[P_HALL_TIMEOUT]:
        return 0.0
    interval = period if elapsed <= period else elapsed
    return x[X_EDGE_SIGN] * SECTOR_WIDTH / (p[P_PP] * interval)
