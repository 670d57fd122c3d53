"""The structured wake sheet: fixed-capacity buffers, shedding and Lagrangian convection.

docs/method.md §5. Node rows W_0 (oldest) .. W_L (newest) of N_s + 1 free nodes. Each node row
left the trailing edge at one step and carries the bound circulation of that step,
``node_mu[k]`` = mu_K(t_k): the doublet strength of the sheet is linear between node rows, and
panel row k (joining W_k and W_k+1) has the mean strength ``mu[k]`` of its two node rows.
Helmholtz: the strengths are frozen on material rows, so shed circulation is conserved.
Between W_L and the trailing edge lies the newest panel (the solver owns it: it moves with the
body), released into this sheet at the end of each step. Buffers are allocated once for the run.

A jump of the bound circulation inside a step (the active pitch law's switches: the pitch rate,
hence mu_K, jumps at an instant t_s between two steps) is shed as a step of strength at the
fraction of its panel row where the fluid that left the trailing edge at t_s lies, not as part
of the linear ramp between the node rows (:func:`step_profile`; docs/method.md §8.2). A row's
``steps`` keep it: its mean strength includes it, and its sub-rows near the trailing edge follow it.

Panel corners run (W_k+1,j, W_k+1,j+1, W_k,j+1, W_k,j): counter-clockwise about a normal that
points to the side continuing the upper surface, so that mu_wake = [phi] = phi_upper - phi_lower.
"""

from __future__ import annotations

import numpy as np


class WakeCapacityError(RuntimeError):
    """More rows were shed than the buffers were sized for."""


def sheet_corners(nodes: np.ndarray) -> np.ndarray:
    """Panel corners of a structured sheet of node rows (R + 1, N_s + 1, 3), oldest row first:
    (R * N_s, 4, 3) in the wake's corner order (see the module docstring)."""
    corners = np.stack([nodes[1:, :-1], nodes[1:, 1:], nodes[:-1, 1:], nodes[:-1, :-1]], axis=2)
    return corners.reshape(-1, 4, 3)


def step_profile(lower, upper, fraction):
    """Mean over [lower, upper] of c(t) = (1 - t) - [t < fraction]: the strength a jump of unit size
    adds to a panel row, as a function of the fraction t along it (0 at its older node row, 1 at
    its younger one), when the jump happened at ``fraction`` of the row's step.

    The row's node strengths are mu_K before the step and mu_K after it (the jump included), and
    the linear ramp between them spreads the jump d over the row; the true strength is the pre-jump
    branch on the older part, t < fraction, and the post-jump branch on the younger part. c is the
    difference for d = 1: zero at both node rows, a step of +1 at ``fraction``, and a ramp that
    removes the jump from the linear part. Its mean over the whole row is 1/2 - fraction.

    Parameters
    ----------
    lower, upper : array_like
        Sub-row bounds, 0 <= lower < upper <= 1.
    fraction : float
        (t_s - t_{n-1}) / dt of the jump, in [0, 1].
    """
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    older = np.clip((fraction - lower) / (upper - lower), 0.0, 1.0)  # the share of the sub-row shed before t_s
    return 1.0 - 0.5 * (lower + upper) - older


class Wake:
    """Fixed-capacity wake of ``num_spanwise`` strips.

    Parameters
    ----------
    capacity : int
        Maximum number of frozen panel rows (one is released per time step).
    num_spanwise : int
        Strips N_s (0 for a body that sheds no wake).
    """

    def __init__(self, capacity: int, num_spanwise: int) -> None:
        self.capacity = int(capacity)
        self.num_spanwise = int(num_spanwise)
        columns = self.num_spanwise + 1 if self.num_spanwise else 0  # a body without a TE sheds nothing
        self.nodes = np.zeros((self.capacity + 1, columns, 3))
        self.previous_velocity = np.zeros_like(self.nodes)
        self.moves = np.zeros(self.capacity + 1, dtype=np.int64)  # convection steps done per node row
        # Travel time per node row in base steps (= moves on a uniform schedule; tbem.schedule): what
        # decides when a row stops rolling up, or starts to.
        self.travel = np.zeros(self.capacity + 1)
        self.mu = np.zeros((self.capacity, self.num_spanwise))
        self.node_mu = np.zeros((self.capacity + 1, self.num_spanwise))
        self.shed_time = np.zeros(self.capacity)  # when each row left the body [s]
        #: Panel row -> [(d, fraction)]: the jumps of mu_K (N_s,) shed inside the row's step (step_profile).
        self.steps: dict[int, list[tuple[np.ndarray, float]]] = {}
        self.num_rows = 0
        self._started = False

    @property
    def num_node_rows(self) -> int:
        """Active node rows (num_rows + 1 once started)."""
        return self.num_rows + 1 if self._started else 0

    @property
    def active_nodes(self) -> np.ndarray:
        """View of the active node rows, (num_rows + 1, N_s + 1, 3), oldest first. [m]"""
        return self.nodes[: self.num_node_rows]

    @property
    def newest_nodes(self) -> np.ndarray | None:
        """The newest free node row W_L, the far edge of the newest panel, (N_s + 1, 3) [m]; None
        before the first release."""
        return self.nodes[self.num_node_rows - 1] if self._started else None

    @property
    def active_mu(self) -> np.ndarray:
        """View of the active (mean) panel-row strengths, (num_rows, N_s). [m²/s]"""
        return self.mu[: self.num_rows]

    @property
    def active_node_mu(self) -> np.ndarray:
        """View of the node-row strengths mu_K(t_k), (num_rows + 1, N_s). [m²/s]"""
        return self.node_mu[: self.num_node_rows]

    def panel_corners(self) -> np.ndarray:
        """Corners of the frozen panels, (num_rows * N_s, 4, 3), row-major (oldest row first)."""
        return sheet_corners(self.active_nodes)

    def convect(self, velocity: np.ndarray, dt: float, previous_dt: float | None = None,
                travel: float = 1.0) -> None:
        """Move every active node with ``velocity`` (num_rows + 1, N_s + 1, 3) [m/s] over dt [s].

        Adams-Bashforth 2, x += dt (3/2 u^n - 1/2 u^(n-1)), and Euler for a node row's first
        move: second order at the cost of one velocity evaluation a step. After a step of another
        length, ``previous_dt`` = h [s], the variable-step form with omega = dt / h:
        x += dt ((1 + omega / 2) u^n - (omega / 2) u^(n-1)). ``travel`` is dt in base steps.
        """
        rows = self.num_node_rows
        first = self.moves[:rows] == 0
        if previous_dt is None or previous_dt == dt:
            multistep = 1.5 * velocity - 0.5 * self.previous_velocity[:rows]
        else:
            w = 0.5 * dt / previous_dt
            multistep = (1.0 + w) * velocity - w * self.previous_velocity[:rows]
        step = np.where(first[:, None, None], velocity, multistep)
        self.nodes[:rows] += dt * step
        self.previous_velocity[:rows] = velocity
        self.moves[:rows] += 1
        self.travel[:rows] += travel

    def release(self, nodes: np.ndarray, velocity: np.ndarray, node_mu: np.ndarray, time: float,
                steps=(), travel: float = 1.0) -> None:
        """Freeze the newest panel into the sheet (the first call only places the first free node
        row: the starting panel's vorticity is then the edge of the sheet, the starting vortex).

        Parameters
        ----------
        nodes : ndarray of shape (N_s + 1, 3)
            Its trailing-edge row after its first move (Euler with ``velocity``). [m]
        velocity : ndarray of shape (N_s + 1, 3)
            The velocity of that first move (the Adams-Bashforth history of the new row). [m/s]
        node_mu : ndarray of shape (N_s,)
            The bound circulation mu_K at the release, the strength the new node row carries; the
            new panel row gets the mean of it and the previous node row's. [m²/s]
        time : float
            When the row left the body. [s]
        steps : sequence of (ndarray of shape (N_s,), float)
            The jumps of mu_K inside the row's step, each with the fraction of the step at which
            it happened: the row's mean gains d (1/2 - fraction) (:func:`step_profile`). [m²/s]
        travel : float
            The first move's step in base steps (1 on a uniform schedule).
        """
        if not self._started:
            self.nodes[0], self.previous_velocity[0], self.moves[0] = nodes, velocity, 1
            self.travel[0] = travel
            self.node_mu[0] = node_mu
            self._started = True
            return
        if self.num_rows >= self.capacity:
            raise WakeCapacityError(f"wake capacity of {self.capacity} rows exceeded")
        k = self.num_rows
        self.mu[k] = 0.5 * (self.node_mu[k] + node_mu)
        if steps:
            self.steps[k] = [(np.asarray(d, dtype=float), float(f)) for d, f in steps]
            for d, f in self.steps[k]:
                self.mu[k] += d * (0.5 - f)
        self.node_mu[k + 1] = node_mu
        self.shed_time[k] = time
        self.nodes[k + 1] = nodes
        self.previous_velocity[k + 1] = velocity
        self.moves[k + 1] = 1
        self.travel[k + 1] = travel
        self.num_rows += 1
