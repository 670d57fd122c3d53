"""The public per-step record: what observers, writers and diagnostics see of a step.

Observers (:attr:`tbem.unsteady.Simulation.observers`) receive a :class:`StepRecord`, never the
solver itself, so an output or a diagnostic depends only on this record's fields, and
diagnostics read the same quantities back from disk. Arrays are read-only views valid during the
observer call; copy what you keep (the wake buffers move on with the next step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbem.kinematics import BodyState


def _frozen(a: np.ndarray) -> np.ndarray:
    view = np.asarray(a).view()
    view.flags.writeable = False
    return view


@dataclass(frozen=True)
class StepRecord:
    """One solved step at t_n, frame A, SI units.

    Attributes
    ----------
    n : int
        Step index.
    t : float
        Time t_n (n dt on a uniform schedule, tbem.schedule). [s]
    dt : float
        The step to the next instant, t_{n+1} - t_n. [s]
    state : BodyState
        Heave and pitch at t_n.
    body_nodes : ndarray of shape (n_i + 1, n_j + 1, 3)
        Body node grid, posed. [m]
    mu, sigma, cp : ndarray of shape (N,)
        Body doublet [m²/s], source [m/s] and pressure coefficient [-] per panel (row-major on the
        body grid).
    normal, area : ndarray of shape (N, 3), (N,)
        Posed unit normals [-] and panel areas [m²].
    panel_force : ndarray of shape (N, 3)
        Pressure force per panel. [N]
    force, moment : ndarray of shape (3,)
        Total pressure force [N] and moment about the pitch axis [N m].
    pitch_moment : float
        Nose-up moment about the pitch axis, M_theta = -M_z. [N m]
    mu_kutta : ndarray of shape (N_s,)
        mu_K^n, the bound circulation per strip: the newest panel's strength at the trailing edge. [m²/s]
    mu_kutta_previous : ndarray of shape (N_s,)
        mu_K^(n-1), the newest panel's strength at its far edge. [m²/s]
    te_nodes : ndarray of shape (N_s + 1, 3)
        Trailing-edge nodes, posed. [m]
    wake_nodes : ndarray of shape (L + 1, N_s + 1, 3)
        Free wake node rows, oldest first; the last row is the newest panel's far edge. [m]
    wake_mu : ndarray of shape (L, N_s)
        Frozen doublet strength of each wake panel row, oldest first. [m²/s]
    wake_shed_time : ndarray of shape (L,)
        Time at which each wake row left the body. [s]
    """

    n: int
    t: float
    dt: float
    state: BodyState
    body_nodes: np.ndarray
    mu: np.ndarray
    sigma: np.ndarray
    cp: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    panel_force: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    pitch_moment: float
    mu_kutta: np.ndarray
    mu_kutta_previous: np.ndarray
    te_nodes: np.ndarray
    wake_nodes: np.ndarray
    wake_mu: np.ndarray
    wake_shed_time: np.ndarray

    def __post_init__(self):
        for name in ("body_nodes", "mu", "sigma", "cp", "normal", "area", "panel_force", "force", "moment",
                     "mu_kutta", "mu_kutta_previous", "te_nodes", "wake_nodes", "wake_mu", "wake_shed_time"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def wake_sheet(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole doublet sheet behind the body, oldest row first, ending at the trailing edge:
        the frozen rows and then the newest panel at its mean strength (mu_K^n + mu_K^(n-1)) / 2
        (its strength is linear between the two). Returns (nodes (L + 2, N_s + 1, 3) [m],
        mu (L + 1, N_s) [m²/s]), new arrays."""
        if self.te_nodes.shape[0] == 0:
            return np.zeros((0, 0, 3)), np.zeros((0, 0))
        nodes = np.concatenate([self.wake_nodes, self.te_nodes[None]], axis=0)
        mu = np.concatenate([self.wake_mu, 0.5 * (self.mu_kutta + self.mu_kutta_previous)[None]], axis=0)
        return nodes, mu
