"""The structured wake sheet: fixed-capacity buffers, shedding and Lagrangian convection.

docs/method.md §5: node rows W_0 (oldest) .. W_L (the newest, attached to the far edge of the Kutta
strip), N_s + 1 nodes a row; panel row k joins W_k and W_k+1 and carries the frozen doublet
strength mu[k] (Helmholtz: mu is constant on material panels, so shed circulation is conserved
by construction). Buffers are allocated once for the whole run; ``num_rows`` counts the active
panel rows.

Panel corners run (W_k+1,j, W_k+1,j+1, W_k,j+1, W_k,j): counter-clockwise about a normal that
points to the side continuing the upper surface, the orientation of the Kutta strip, so that
mu_wake = [phi] = phi_upper - phi_lower.
"""

from __future__ import annotations

import numpy as np


class WakeCapacityError(RuntimeError):
    """More rows were shed than the buffers were sized for."""


class Wake:
    """Fixed-capacity wake of ``num_spanwise`` strips.

    Parameters
    ----------
    capacity : int
        Maximum number of panel rows (one is shed per time step).
    num_spanwise : int
        Strips N_s.
    """

    def __init__(self, capacity: int, num_spanwise: int) -> None:
        self.capacity = int(capacity)
        self.num_spanwise = int(num_spanwise)
        columns = self.num_spanwise + 1 if self.num_spanwise else 0  # a body without a TE sheds nothing
        self.nodes = np.zeros((self.capacity + 1, columns, 3))
        self.previous_velocity = np.zeros_like(self.nodes)
        self.moves = np.zeros(self.capacity + 1, dtype=np.int64)  # convection steps done per node row
        self.mu = np.zeros((self.capacity, self.num_spanwise))
        self.shed_time = np.zeros(self.capacity)  # when each row left the body [s]
        self.num_rows = 0
        self._started = False

    @property
    def num_node_rows(self) -> int:
        """Active node rows (num_rows + 1 once started)."""
        return self.num_rows + 1 if self._started else 0

    def start(self, attached: np.ndarray) -> None:
        """Place the first (attached) node row. attached : (N_s + 1, 3) [m]"""
        self.nodes[0] = attached
        self.moves[0] = 0
        self.num_rows = 0
        self._started = True

    @property
    def active_nodes(self) -> np.ndarray:
        """View of the active node rows, (num_rows + 1, N_s + 1, 3). [m]"""
        return self.nodes[: self.num_node_rows]

    @property
    def active_mu(self) -> np.ndarray:
        """View of the active strengths, (num_rows, N_s). [m²/s]"""
        return self.mu[: self.num_rows]

    def panel_corners(self) -> np.ndarray:
        """Corners of the active panels, (num_rows * N_s, 4, 3), row-major (oldest row first)."""
        w = self.active_nodes
        corners = np.stack([w[1:, :-1], w[1:, 1:], w[:-1, 1:], w[:-1, :-1]], axis=2)
        return corners.reshape(-1, 4, 3)

    def attach(self, attached: np.ndarray) -> None:
        """Place the attached (newest, not yet moved) node row, (N_s + 1, 3) [m]: the solver puts it
        at the Kutta strip's far edge of the pose being solved."""
        if self.moves[self.num_rows] != 0:
            raise RuntimeError("the attached wake row has already moved")
        self.nodes[self.num_rows] = attached

    def convect(self, velocity: np.ndarray, dt: float) -> None:
        """Move every active node with ``velocity`` (num_rows + 1, N_s + 1, 3) [m/s] over dt [s].

        Adams-Bashforth 2, x += dt (3/2 u^n - 1/2 u^(n-1)), and Euler for a node row's first
        move (docs/method.md §5.1): second order at the cost of one velocity evaluation a step.
        """
        rows = self.num_node_rows
        first = self.moves[:rows] == 0
        step = np.where(first[:, None, None], velocity, 1.5 * velocity - 0.5 * self.previous_velocity[:rows])
        self.nodes[:rows] += dt * step
        self.previous_velocity[:rows] = velocity
        self.moves[:rows] += 1

    def shed(self, attached: np.ndarray, mu_row: np.ndarray, time: float = 0.0) -> None:
        """Freeze the attached row into the sheet with strengths ``mu_row`` (N_s,), shed at ``time``
        [s], and attach a new node row ``attached`` (N_s + 1, 3) at the current strip edge."""
        if self.num_rows >= self.capacity:
            raise WakeCapacityError(f"wake capacity of {self.capacity} rows exceeded")
        k = self.num_rows
        self.mu[k] = mu_row
        self.shed_time[k] = time
        self.nodes[k + 1] = attached
        self.moves[k + 1] = 0
        self.previous_velocity[k + 1] = 0.0
        self.num_rows += 1
