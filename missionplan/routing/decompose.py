"""Connectivity-constrained k-means (paper §3.2): one cluster of points per vehicle.

Plain k-means (k-means++ seeding, a few restarts) clusters a vehicle class's points.  Inside a
cluster, points are linked when the straight leg between them is clear of obstacles and not
much longer than the layout's spacing; a cluster whose points fall into several such
components keeps its largest one, and every other component moves to the nearest cluster it
can reach (a clear leg from one of its points), or failing that to the cluster nearest by
obstacle-avoiding travel cost.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

LINK_FACTOR = 3.0  # link radius: this many times the median nearest-neighbour distance


def kmeans(xy: np.ndarray, k: int, rng: np.random.Generator, *, restarts: int = 4, iterations: int = 100) -> np.ndarray:
    """Lloyd's k-means with k-means++ seeding; returns labels in 0..k-1 (every cluster non-empty)."""
    n = len(xy)
    if k >= n:
        return np.arange(n) % k
    best_labels, best_inertia = None, np.inf
    for _ in range(restarts):
        centres = [xy[rng.integers(n)]]
        d2 = ((xy - centres[0]) ** 2).sum(axis=1)
        for _c in range(1, k):
            p = d2 / d2.sum() if d2.sum() > 0 else np.full(n, 1.0 / n)
            centres.append(xy[rng.choice(n, p=p)])
            d2 = np.minimum(d2, ((xy - centres[-1]) ** 2).sum(axis=1))
        c = np.array(centres)
        labels = np.zeros(n, dtype=np.int64)
        for it in range(iterations):
            dist = ((xy[:, None, :] - c[None, :, :]) ** 2).sum(axis=2)
            new = dist.argmin(axis=1)
            if it and np.array_equal(new, labels):
                break
            labels = new
            for j in range(k):
                members = labels == j
                if members.any():
                    c[j] = xy[members].mean(axis=0)
                else:  # an empty cluster takes the point farthest from its centre
                    far = dist[np.arange(n), labels].argmax()
                    labels[far] = j
                    c[j] = xy[far]
        inertia = ((xy - c[labels]) ** 2).sum()
        if inertia < best_inertia:
            best_inertia, best_labels = inertia, labels.copy()
    return best_labels


def link_graph(xy: np.ndarray, straight: np.ndarray) -> np.ndarray:
    """(n, n) bool: points a clear, short leg apart."""
    n = len(xy)
    d = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2))
    if n < 2:
        return np.zeros((n, n), dtype=bool)
    nn = np.where(np.eye(n, dtype=bool), np.inf, d).min(axis=1)
    radius = LINK_FACTOR * float(np.median(nn))
    links = straight & (d <= radius)
    np.fill_diagonal(links, False)
    return links


def _components(links: np.ndarray, members: np.ndarray) -> list[np.ndarray]:
    sub = links[np.ix_(members, members)]
    ncomp, lab = connected_components(csr_matrix(sub), directed=False)
    comps = [members[lab == c] for c in range(ncomp)]
    return sorted(comps, key=len, reverse=True)


def connected_kmeans(
    xy: np.ndarray, k: int, straight: np.ndarray, cost: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Labels 0..k-1 for the points ``xy``; ``straight``/``cost`` are (n, n) among these points."""
    n = len(xy)
    labels = kmeans(xy, k, rng)
    if k == 1 or n <= k:
        return labels
    links = link_graph(xy, straight)
    for _round in range(10):
        changed = False
        for c in range(k):
            members = np.flatnonzero(labels == c)
            if len(members) == 0:
                continue
            comps = _components(links, members)
            for comp in comps[1:][::-1]:  # smallest stray components first
                others = np.flatnonzero(labels != c)
                if len(others) == 0:
                    break
                linked = links[np.ix_(comp, others)]
                if linked.any():
                    d = np.where(linked, cost[np.ix_(comp, others)], np.inf)
                else:
                    d = cost[np.ix_(comp, others)]
                target = labels[others[np.unravel_index(np.argmin(d), d.shape)[1]]]
                labels[comp] = target
                changed = True
        if not changed:
            break
    # A cluster may have been emptied by the moves: give it the point of the largest cluster
    # farthest from that cluster's centre, so that every vehicle has work.
    for c in range(k):
        if not (labels == c).any():
            sizes = np.bincount(labels, minlength=k)
            big = int(sizes.argmax())
            members = np.flatnonzero(labels == big)
            centre = xy[members].mean(axis=0)
            far = members[((xy[members] - centre) ** 2).sum(axis=1).argmax()]
            labels[far] = c
    return labels
