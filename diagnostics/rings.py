"""Vortex rings of the wake sheet, read from its doublet field (docs/method.md §10).

A constant-strength doublet sheet is a lattice of vortex rings: the doublet value is the
circulation of the equivalent ring, and the vortex lines are the iso-mu lines (gamma = n x grad mu
is tangent to them). On the structured wake grid (rows = shedding time, oldest first, x strips =
span) the shed circulation of one half period is a connected region of one sign of mu_w, bounded
by the mu = 0 line and the sheet's edges (which carry the tip vortices). Rolled up, each region
is one ring of the reverse Karman street. Per region r:

* circulation Gamma_r = max |mu_w| (the whole bundle of vortex lines it holds);
* vector area A_r = sum a, size R_r = sqrt(|A_r| / pi);
* impulse I_r = -rho sum mu_w a (the hydrodynamic impulse of a doublet sheet, our signs: a sphere
  moving with V gets +rho Vol V / 2; Lamb 1932 Ch. VI), jet angle psi_r = atan2(|I_perp|, I_x);
* coherence kappa_r = |I_r| / (rho Gamma_r |A_r|): 1 for a flat top-hat mu (one ring of
  circulation Gamma on the region's edge), smaller for a broad, graded region; not bounded by 1
  once the sheet rolls up (docs/method.md §10.3);
* centroid (|mu| A weighted), streamwise spacing to the next ring, tilt of its plane,
  arc length L of the sheet it holds and the formation-time analogue L/D, D = 2 R
  (Gharib, Rambod & Shariff 1998, J. Fluid Mech. 360: 121-140).

Regions that touch the newest row (still forming at the trailing edge) or the oldest row (the
starting vortex) are incomplete and not rings; regions whose peak |mu| is below
``FRAGMENT_FRACTION`` of the sheet's are fragments (a tip's sign flicker), counted, not rings.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: A region whose peak |mu| is below this fraction of the sheet's largest |mu| is a fragment.
FRAGMENT_FRACTION = 0.05


@dataclass(frozen=True)
class Ring:
    """One vortex ring of the wake sheet (SI units, frame A; see the module docstring).

    Attributes
    ----------
    sign : int
        Sign of mu_w in the region (+1 or -1).
    rows : tuple of int
        First and last wake panel row of the region (0 = oldest).
    shed_time : tuple of float
        When its first and last rows left the trailing edge. [s]
    panels : int
        Panels in the region.
    circulation : float
        Gamma = max |mu_w|. [m²/s]
    vector_area : ndarray (3,)
        A = sum a. [m²]
    radius : float
        R = sqrt(|A| / pi). [m]
    impulse : ndarray (3,)
        I = -rho sum mu a. [kg m/s]
    jet_angle_deg : float
        atan2(|I_perp|, I_x): 0 for a jet straight downstream. [deg]
    tilt_deg : float
        Angle between the ring's plane normal A and the streamwise axis, in [0, 90]. [deg]
    coherence : float
        kappa = |I| / (rho Gamma |A|). [-]
    centroid : ndarray (3,)
        |mu| A weighted centroid. [m]
    sheet_length : float
        L, arc length of the sheet through the region along the strip of its peak. [m]
    formation_number : float
        L / D with D = 2 R. [-]
    """

    sign: int
    rows: tuple
    shed_time: tuple
    panels: int
    circulation: float
    vector_area: np.ndarray
    radius: float
    impulse: np.ndarray
    jet_angle_deg: float
    tilt_deg: float
    coherence: float
    centroid: np.ndarray
    sheet_length: float
    formation_number: float

    def to_dict(self) -> dict:
        """JSON-ready (arrays as lists)."""
        d = asdict(self)
        return {k: (v.tolist() if isinstance(v, np.ndarray) else list(v) if isinstance(v, tuple) else v)
                for k, v in d.items()}


def sheet_impulse(mu: np.ndarray, vector_area: np.ndarray, density: float) -> np.ndarray:
    """I = -rho sum mu a of doublet panels (any shape (..., ) with vector areas (..., 3)). [kg m/s]

    Exact for constant-strength panels; the body's I_B and the wake's I_W alike.
    """
    mu = np.asarray(mu, dtype=float).reshape(-1)
    a = np.asarray(vector_area, dtype=float).reshape(-1, 3)
    return -float(density) * (mu @ a)


def _region_metrics(mask, mu, centroid, vector_area, nodes, shed, density) -> dict:
    m = mu[mask]
    a = vector_area[mask]
    gamma = float(np.max(np.abs(m)))
    A = a.sum(axis=0)
    impulse = sheet_impulse(m, a, density)
    weight = np.abs(m) * np.linalg.norm(a, axis=1)
    centre = (weight[:, None] * centroid[mask]).sum(axis=0) / max(weight.sum(), 1e-300)
    norm_A, norm_I = float(np.linalg.norm(A)), float(np.linalg.norm(impulse))
    rows = np.nonzero(mask.any(axis=1))[0]
    k0, k1 = int(rows[0]), int(rows[-1])
    # L: the sheet's arc length through the region, along the strip where |mu| peaks, over the
    # rows the region holds on that strip (the mu = 0 line is tilted across the span, so the
    # region's row span over all strips would overstate it).
    peak = np.unravel_index(np.argmax(np.where(mask, np.abs(mu), -1.0)), mu.shape)
    j = int(peak[1])
    on_strip = np.nonzero(mask[:, j])[0]
    column = 0.5 * (nodes[:, j] + nodes[:, j + 1])  # node rows along the strip's mid-line
    length = float(np.sum(np.linalg.norm(np.diff(column[on_strip[0]: on_strip[-1] + 2], axis=0), axis=1)))
    radius = float(np.sqrt(norm_A / np.pi))
    return dict(
        sign=int(np.sign(m[np.argmax(np.abs(m))])), rows=(k0, k1), shed_time=(float(shed[k0]), float(shed[k1])),
        panels=int(mask.sum()), circulation=gamma, vector_area=A, radius=radius, impulse=impulse,
        jet_angle_deg=float(np.degrees(np.arctan2(np.hypot(impulse[1], impulse[2]), impulse[0]))),
        tilt_deg=float(np.degrees(np.arccos(min(1.0, abs(A[0]) / max(norm_A, 1e-300))))),
        coherence=norm_I / max(density * gamma * norm_A, 1e-300), centroid=centre, sheet_length=length,
        formation_number=length / max(2.0 * radius, 1e-300))


def regions(mu: np.ndarray) -> list[np.ndarray]:
    """Boolean masks of the connected regions of one sign of mu (4-connected, scipy.ndimage.label),
    ordered by their first row (oldest first)."""
    from scipy import ndimage

    out = []
    for sign in (1.0, -1.0):
        labels, count = ndimage.label(sign * mu > 0.0)
        out += [labels == i for i in range(1, count + 1)]
    return sorted(out, key=lambda m: (int(np.nonzero(m.any(axis=1))[0][0]), -int(m.sum())))


@dataclass(frozen=True)
class RingAnalysis:
    """The rings of one snapshot and what was set aside.

    Attributes
    ----------
    rings : list of Ring
        Complete rings, oldest first.
    incomplete : int
        Regions touching the newest or the oldest row.
    fragments : int
        Regions below FRAGMENT_FRACTION of the peak |mu|.
    tip_circulation : float
        Amplitude of the mid-span |mu_w| over the rows of the last period: the trailing
        circulation of one half span, which the tip vortex carries once the sheet rolls up. [m²/s]
    tip_vortex_spacing : float
        b', the spanwise distance between the centroids of the two half spans' trailing
        vorticity, on the row of that amplitude, with the nodes where they are now: [m]
        b' = sum_j mu_j dz_j / mu_mid (summation by parts of sum_k gamma_k |z_k|, the streamwise
        segments' jumps gamma_k = mu_(k-1) - mu_k). pi/4 of the span for an elliptic load on a
        flat sheet, s for a uniform one; more than pi/4 for a rectangular wing's fuller load, and
        less as the sheet rolls up and the tips move inboard.
    wavelength : float or None
        Streamwise distance between successive rings of one sign (mean), or None. [m]
    spacings : list of float
        Streamwise centroid distance |x_next - x| from each ring to the next (younger) one. [m]
    """

    rings: list
    incomplete: int
    fragments: int
    tip_circulation: float
    wavelength: float | None
    spacings: list
    tip_vortex_spacing: float = float("nan")

    def last_period(self, count: int = 2) -> list:
        """The ``count`` youngest complete rings (one period holds two)."""
        return self.rings[-count:]


def find_rings(snapshot, density: float, period: float) -> RingAnalysis:
    """Rings of a :class:`diagnostics.rundir.Snapshot` (see the module docstring).

    Parameters
    ----------
    snapshot : Snapshot
        A saved step (wake_mu, wake_centroid, wake_vector_area, wake_nodes, wake_shed_time).
    density : float
        rho. [kg/m³]
    period : float
        T_p, which rows make up the last period. [s]
    """
    mu = snapshot.wake_mu
    R = mu.shape[0]
    if R < 3:
        return RingAnalysis([], 0, 0, 0.0, None, [], float("nan"))
    peak = float(np.max(np.abs(mu)))
    rings, incomplete, fragments = [], 0, 0
    for mask in regions(mu):
        rows = np.nonzero(mask.any(axis=1))[0]
        if rows[0] == 0 or rows[-1] == R - 1:
            incomplete += 1
            continue
        if np.max(np.abs(mu[mask])) < FRAGMENT_FRACTION * peak:
            fragments += 1
            continue
        rings.append(Ring(**_region_metrics(mask, mu, snapshot.wake_centroid, snapshot.wake_vector_area,
                                            snapshot.wake_nodes, snapshot.wake_shed_time, density)))
    spacings = [abs(float(b.centroid[0] - a.centroid[0])) for a, b in zip(rings, rings[1:])]
    same = []  # successive rings of one sign (a missing or split ring must not pair opposite signs)
    for sign in (1, -1):
        xs = [r.centroid[0] for r in rings if r.sign == sign]
        same += [abs(float(b - a)) for a, b in zip(xs, xs[1:])]
    wavelength = float(np.mean(same)) if same else None
    shed = snapshot.wake_shed_time
    t_end = float(shed[-1])
    half_step = 0.5 * float(np.min(np.diff(shed))) if len(shed) > 1 else 0.0
    recent = shed > t_end - period + half_step  # one period of rows, robust to round-off in the times
    mid = mu.shape[1] // 2
    middle = mu[:, mid] if mu.shape[1] % 2 else 0.5 * (mu[:, mid - 1] + mu[:, mid])
    tip, spacing = 0.0, float("nan")
    if np.any(recent):
        row = int(np.flatnonzero(recent)[np.argmax(np.abs(middle[recent]))])
        tip = float(abs(middle[row]))
        z = 0.5 * (snapshot.wake_nodes[row, :, 2] + snapshot.wake_nodes[row + 1, :, 2])  # the row's node columns
        if tip > 0.0:
            spacing = abs(float(np.sum(mu[row] * np.diff(z)) / middle[row]))  # abs: the strips may run along -z
    return RingAnalysis(rings, incomplete, fragments, tip, wavelength, spacings, spacing)


def vortex_lines(snapshot, levels=None) -> list[tuple[float, np.ndarray]]:
    """Vortex lines of the sheet as iso-mu contours mapped to 3D.

    ``skimage.measure.find_contours`` on the (row, strip) grid of mu, padded with mu = 0 beyond
    the tips (the sheet's edge carries the jump to zero: the tip vortex closes each ring), each
    fractional (row, strip) point mapped to 3D by bilinear interpolation of the panel centroids
    (``scipy.ndimage.map_coordinates``, order 1, per coordinate).

    Parameters
    ----------
    levels : sequence of float, optional
        mu levels [m²/s]; default +-(0.1, 0.3, 0.5, 0.7, 0.9) max |mu|.

    Returns
    -------
    list of (level, ndarray (P, 3))
    """
    from scipy.ndimage import map_coordinates
    from skimage.measure import find_contours

    mu = snapshot.wake_mu
    if mu.shape[0] < 2:
        return []
    peak = float(np.max(np.abs(mu)))
    if levels is None:
        levels = [s * f * peak for f in (0.1, 0.3, 0.5, 0.7, 0.9) for s in (1.0, -1.0)]
    padded = np.pad(mu, ((0, 0), (1, 1)))
    centres = np.pad(snapshot.wake_centroid, ((0, 0), (1, 1), (0, 0)), mode="edge")
    out = []
    for level in levels:
        if level == 0.0 or abs(level) > peak:
            continue
        for line in find_contours(padded, level):
            xyz = np.stack([map_coordinates(centres[..., d], line.T, order=1, mode="nearest") for d in range(3)], axis=1)
            out.append((float(level), xyz))
    return out
